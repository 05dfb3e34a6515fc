/*
 * sensor_link.c - COBS, CRC-16/CCITT-FALSE and frame building (see sensor_link.h).
 * Byte order is produced with shifts, so the code is independent of the CPU's endianness.
 *
 * SPDX-License-Identifier: Apache-2.0
 */
#include "sensor_link.h"

uint16_t sl_crc16(const uint8_t *data, size_t len, uint16_t crc)
{
  /* poly 0x1021, MSB first, no reflection, xorout 0; start with crc = 0xFFFF */
  size_t i;
  int bit;
  for (i = 0; i < len; ++i) {
    crc ^= (uint16_t)((uint16_t)data[i] << 8);
    for (bit = 0; bit < 8; ++bit) {
      if (crc & 0x8000u) {
        crc = (uint16_t)((crc << 1) ^ 0x1021u);
      } else {
        crc = (uint16_t)(crc << 1);
      }
    }
  }
  return crc;
}

size_t sl_cobs_encode(const uint8_t *data, size_t len, uint8_t *out)
{
  size_t read = 0;
  size_t write = 1;
  size_t code_pos = 0;
  uint8_t code = 1;
  while (read < len) {
    if (data[read] == 0) {
      out[code_pos] = code;
      code_pos = write++;
      code = 1;
    } else {
      out[write++] = data[read];
      if (++code == 0xFF) {
        out[code_pos] = code;
        code = 1;
        if (read + 1 == len) {
          /* A full 254-byte block ends the data: no empty trailing block. */
          return write;
        }
        code_pos = write++;
      }
    }
    ++read;
  }
  out[code_pos] = code;
  return write;
}

static void put_u16(uint8_t *p, uint16_t v)
{
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)((v >> 8) & 0xFFu);
  p[2] = (uint8_t)((v >> 16) & 0xFFu);
  p[3] = (uint8_t)(v >> 24);
}

size_t sl_build_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                      size_t payload_len, uint8_t *frame)
{
  size_t i;
  size_t n = SL_HEADER_SIZE + payload_len;
  frame[0] = SL_PROTOCOL_VERSION;
  frame[1] = type;
  put_u16(frame + 2, seq);
  put_u32(frame + 4, t_us);
  for (i = 0; i < payload_len; ++i) {
    frame[SL_HEADER_SIZE + i] = payload[i];
  }
  put_u16(frame + n, sl_crc16(frame, n, 0xFFFFu));
  return n + SL_CRC_SIZE;
}

size_t sl_encode_wire(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                      size_t payload_len, uint8_t *wire)
{
  uint8_t frame[SL_MAX_FRAME_SIZE];
  size_t n;
  if (payload_len > SL_MAX_PAYLOAD_SIZE) {
    return 0;
  }
  n = sl_build_frame(type, seq, t_us, payload, payload_len, frame);
  n = sl_cobs_encode(frame, n, wire);
  wire[n] = 0x00;
  return n + 1;
}

size_t sl_pack_imu(const sl_imu_t *imu, uint8_t *p)
{
  int i;
  for (i = 0; i < 6; ++i) {
    p[i] = imu->gyro[i];
    p[6 + i] = imu->accel[i];
    p[12 + i] = imu->mag[i];
  }
  p[18] = imu->gyro_status;
  p[19] = imu->flags;
  return SL_IMU_PAYLOAD_SIZE;
}

size_t sl_pack_encoders(const int32_t counts[3], uint8_t *p)
{
  int i;
  for (i = 0; i < 3; ++i) {
    put_u32(p + 4 * i, (uint32_t)counts[i]);
  }
  return SL_ENCODERS_PAYLOAD_SIZE;
}

size_t sl_pack_hello(const sl_hello_t *h, uint8_t *p)
{
  p[0] = SL_FW_MAJOR;
  p[1] = SL_FW_MINOR;
  p[2] = SL_FW_PATCH;
  p[3] = h->flags;
  p[4] = h->l3g_who_am_i;
  p[5] = h->adxl_devid;
  p[6] = h->hmc_id[0];
  p[7] = h->hmc_id[1];
  p[8] = h->hmc_id[2];
  p[9] = h->l3g_ctrl_reg1;
  p[10] = h->l3g_ctrl_reg4;
  p[11] = h->adxl_bw_rate;
  p[12] = h->adxl_data_format;
  p[13] = h->hmc_cra;
  p[14] = h->hmc_crb;
  p[15] = h->hmc_mode;
  put_u32(p + 16, h->counts_per_rev);
  put_u32(p + 20, h->imu_period_us);
  put_u32(p + 24, h->encoder_period_us);
  return SL_HELLO_PAYLOAD_SIZE;
}

size_t sl_pack_status(const sl_status_t *s, uint8_t *p)
{
  put_u32(p + 0, s->i2c_errors);
  put_u32(p + 4, s->loop_overruns);
  put_u32(p + 8, s->missed_quadrature[0]);
  put_u32(p + 12, s->missed_quadrature[1]);
  put_u32(p + 16, s->missed_quadrature[2]);
  put_u32(p + 20, s->tx_dropped);
  put_u16(p + 24, s->loop_time_mean_us);
  put_u16(p + 26, s->loop_time_max_us);
  return SL_STATUS_PAYLOAD_SIZE;
}
