/*
 * Host test of firmware/lib/sensor_link.c against the same vectors as the Python codec
 * (src/testbed_drivers/test/test_sensor_link_codec.py). Build and run from the repository
 * root:
 *   gcc -std=c99 -Wall -Wextra -Werror -pedantic -Ifirmware/lib firmware/lib/sensor_link.c \
 *       firmware/test/test_vectors.c -o test_vectors && ./test_vectors
 * Exit status 0 and "ALL PASSED" on success.
 *
 * SPDX-License-Identifier: Apache-2.0
 */
#include <stdio.h>
#include <string.h>

#include "sensor_link.h"

static int failures = 0;
static int checks = 0;

static void check_bytes(const char *name, const uint8_t *got, size_t got_len,
                        const uint8_t *want, size_t want_len)
{
  size_t i;
  ++checks;
  if (got_len == want_len && memcmp(got, want, want_len) == 0) {
    return;
  }
  ++failures;
  printf("FAIL %s: got %u bytes:", name, (unsigned)got_len);
  for (i = 0; i < got_len; ++i) {
    printf(" %02X", got[i]);
  }
  printf("\n  want %u bytes:", (unsigned)want_len);
  for (i = 0; i < want_len; ++i) {
    printf(" %02X", want[i]);
  }
  printf("\n");
}

static void cobs_case(const char *name, const uint8_t *raw, size_t raw_len, const uint8_t *want,
                      size_t want_len)
{
  uint8_t out[600];
  size_t n = sl_cobs_encode(raw, raw_len, out);
  check_bytes(name, out, n, want, want_len);
}

static void test_cobs(void)
{
  static const uint8_t r1[] = {0x00}, w1[] = {0x01, 0x01};
  static const uint8_t r2[] = {0x00, 0x00}, w2[] = {0x01, 0x01, 0x01};
  static const uint8_t r3[] = {0x11, 0x22, 0x00, 0x33}, w3[] = {0x03, 0x11, 0x22, 0x02, 0x33};
  static const uint8_t r4[] = {0x11, 0x22, 0x33, 0x44}, w4[] = {0x05, 0x11, 0x22, 0x33, 0x44};
  static const uint8_t r5[] = {0x11, 0x00, 0x00, 0x00}, w5[] = {0x02, 0x11, 0x01, 0x01, 0x01};
  static const uint8_t w6[] = {0x01};
  uint8_t raw[300], want[300];
  int i;
  cobs_case("cobs 00", r1, sizeof r1, w1, sizeof w1);
  cobs_case("cobs 00 00", r2, sizeof r2, w2, sizeof w2);
  cobs_case("cobs 11 22 00 33", r3, sizeof r3, w3, sizeof w3);
  cobs_case("cobs 11 22 33 44", r4, sizeof r4, w4, sizeof w4);
  cobs_case("cobs 11 00 00 00", r5, sizeof r5, w5, sizeof w5);
  cobs_case("cobs empty", raw, 0, w6, sizeof w6);
  /* 01..FE (254 non-zero) -> FF 01..FE */
  for (i = 0; i < 254; ++i) {
    raw[i] = (uint8_t)(i + 1);
    want[i + 1] = (uint8_t)(i + 1);
  }
  want[0] = 0xFF;
  cobs_case("cobs 254 non-zero", raw, 254, want, 255);
  /* 00 01..FE -> 01 FF 01..FE */
  raw[0] = 0x00;
  for (i = 1; i < 255; ++i) {
    raw[i] = (uint8_t)i;
  }
  want[0] = 0x01;
  want[1] = 0xFF;
  for (i = 1; i < 255; ++i) {
    want[i + 1] = (uint8_t)i;
  }
  cobs_case("cobs 00 + 254 non-zero", raw, 255, want, 256);
  /* 01..FF (255 non-zero) -> FF 01..FE 02 FF */
  for (i = 0; i < 255; ++i) {
    raw[i] = (uint8_t)(i + 1);
  }
  want[0] = 0xFF;
  for (i = 0; i < 254; ++i) {
    want[i + 1] = (uint8_t)(i + 1);
  }
  want[255] = 0x02;
  want[256] = 0xFF;
  cobs_case("cobs 255 non-zero", raw, 255, want, 257);
  /* 02..FF 00 -> FF 02..FF 01 01 */
  for (i = 0; i < 254; ++i) {
    raw[i] = (uint8_t)(i + 2);
    want[i + 1] = (uint8_t)(i + 2);
  }
  raw[254] = 0x00;
  want[0] = 0xFF;
  want[255] = 0x01;
  want[256] = 0x01;
  cobs_case("cobs 02..FF 00", raw, 255, want, 257);
  /* 03..FF 00 01 -> FE 03..FF 02 01 */
  for (i = 0; i < 253; ++i) {
    raw[i] = (uint8_t)(i + 3);
    want[i + 1] = (uint8_t)(i + 3);
  }
  raw[253] = 0x00;
  raw[254] = 0x01;
  want[0] = 0xFE;
  want[254] = 0x02;
  want[255] = 0x01;
  cobs_case("cobs 03..FF 00 01", raw, 255, want, 256);
}

static void test_crc(void)
{
  static const uint8_t check[] = "123456789";
  ++checks;
  if (sl_crc16(check, 9, 0xFFFFu) != 0x29B1u) {
    ++failures;
    printf("FAIL crc16 check value: 0x%04X\n", sl_crc16(check, 9, 0xFFFFu));
  }
}

static void test_frames(void)
{
  /* The hand-built frames of docs/sensor-link-protocol.md / test_sensor_link_codec.py */
  static const uint8_t enc_wire[] = {
    0x0A, 0x01, 0x03, 0x02, 0x01, 0x0D, 0x0C, 0x0B, 0x0A, 0x01, 0x01, 0x01,
    0x0B, 0xFF, 0xFF, 0xFF, 0xFF, 0x78, 0x56, 0x34, 0x12, 0xDB, 0xDF, 0x00};
  static const uint8_t imu_wire[] = {
    0x04, 0x01, 0x02, 0x05, 0x03, 0x88, 0x13, 0x01, 0x05, 0xE8, 0x03, 0x18, 0xFC, 0x01, 0x02,
    0x10, 0x03, 0xF0, 0xFF, 0x0C, 0x01, 0x01, 0x23, 0x04, 0x56, 0xFF, 0xFE, 0x0F, 0x01, 0xF6,
    0x0F, 0x00};
  static const uint8_t hello_wire[] = {
    0x03, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x02, 0x01, 0x01, 0x0D, 0x03, 0xD3, 0xE5,
    0x48, 0x34, 0x33, 0x6F, 0x80, 0x0B, 0x08, 0x18, 0x20, 0x01, 0x02, 0x10, 0x01, 0x03, 0x88,
    0x13, 0x01, 0x03, 0x88, 0x13, 0x01, 0x03, 0x4B, 0xF4, 0x00};
  static const uint8_t status_wire[] = {
    0x0A, 0x01, 0x04, 0xFF, 0xFF, 0xF0, 0xFF, 0xFF, 0xFF, 0x02, 0x01, 0x01, 0x02, 0x01, 0x01,
    0x01, 0x02, 0x03, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x02, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x07, 0x52, 0x03, 0xB0, 0x04, 0x8C, 0x45, 0x00};
  uint8_t payload[SL_MAX_PAYLOAD_SIZE];
  uint8_t wire[SL_MAX_WIRE_SIZE];
  size_t n;
  const int32_t counts[3] = {1, -1, 0x12345678};
  /* gyro +1000, -1000, 0 LE; accel +16, -16, +256 LE; mag X=0x0123 Z=0x0456 Y=-2 BE */
  const sl_imu_t imu = {{0xE8, 0x03, 0x18, 0xFC, 0x00, 0x00},
                        {0x10, 0x00, 0xF0, 0xFF, 0x00, 0x01},
                        {0x01, 0x23, 0x04, 0x56, 0xFF, 0xFE}, 0x0F, SL_IMU_FLAG_MAG_FRESH};
  const sl_hello_t hello = {SL_HELLO_FLAG_BOOT | SL_HELLO_FLAG_HW_QUADRATURE, SL_L3G_WHO_AM_I,
                            SL_ADXL_DEVID, {'H', '4', '3'}, SL_L3G_CTRL_REG1, SL_L3G_CTRL_REG4,
                            SL_ADXL_BW_RATE, SL_ADXL_DATA_FORMAT, SL_HMC_CRA, SL_HMC_CRB,
                            SL_HMC_MODE, SL_COUNTS_PER_REV, SL_SAMPLE_PERIOD_US,
                            SL_SAMPLE_PERIOD_US};
  const sl_status_t status = {2, 1, {3, 0, 256}, 0, 850, 1200};

  n = sl_pack_encoders(counts, payload);
  n = sl_encode_wire(SL_MSG_ENCODERS, 0x0102, 0x0A0B0C0Du, payload, n, wire);
  check_bytes("encoder frame", wire, n, enc_wire, sizeof enc_wire);

  n = sl_pack_imu(&imu, payload);
  n = sl_encode_wire(SL_MSG_IMU, 5, 5000, payload, n, wire);
  check_bytes("imu frame", wire, n, imu_wire, sizeof imu_wire);

  n = sl_pack_hello(&hello, payload);
  n = sl_encode_wire(SL_MSG_HELLO, 0, 0, payload, n, wire);
  check_bytes("hello frame", wire, n, hello_wire, sizeof hello_wire);

  n = sl_pack_status(&status, payload);
  n = sl_encode_wire(SL_MSG_STATUS, 0xFFFF, 0xFFFFFFF0u, payload, n, wire);
  check_bytes("status frame", wire, n, status_wire, sizeof status_wire);
}

int main(void)
{
  test_cobs();
  test_crc();
  test_frames();
  if (failures) {
    printf("%d of %d checks FAILED\n", failures, checks);
    return 1;
  }
  printf("ALL PASSED (%d checks)\n", checks);
  return 0;
}
