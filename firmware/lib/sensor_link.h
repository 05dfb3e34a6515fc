/*
 * sensor_link.h - sensor microcontroller -> PC link, protocol version 1.
 *
 * Portable C99 (no Arduino headers): COBS encoding, CRC-16/CCITT-FALSE and frame building for
 * the GY-80 + wheel-encoder board. Compiles on the MCU (testbed_sensors.ino) and on the host
 * (firmware/test/test_vectors.c checks the same vectors as the Python codec in
 * src/testbed_drivers/testbed_drivers/sensor_link/). Specification: docs/sensor-link-protocol.md.
 *
 * Frame before COBS: version u8 | type u8 | seq u16 | t_us u32 | payload | crc16 (all LE),
 * CRC over everything before it. On the wire: COBS(frame) 0x00.
 *
 * SPDX-License-Identifier: Apache-2.0
 */
#ifndef SENSOR_LINK_H
#define SENSOR_LINK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SL_PROTOCOL_VERSION 1u
#define SL_FW_MAJOR 1u
#define SL_FW_MINOR 0u
#define SL_FW_PATCH 0u

/* Message types */
#define SL_MSG_HELLO 0x01u
#define SL_MSG_IMU 0x02u
#define SL_MSG_ENCODERS 0x03u
#define SL_MSG_STATUS 0x04u

#define SL_HEADER_SIZE 8u
#define SL_CRC_SIZE 2u
#define SL_HELLO_PAYLOAD_SIZE 28u
#define SL_IMU_PAYLOAD_SIZE 20u
#define SL_ENCODERS_PAYLOAD_SIZE 12u
#define SL_STATUS_PAYLOAD_SIZE 28u
#define SL_MAX_PAYLOAD_SIZE 28u
#define SL_MAX_FRAME_SIZE (SL_HEADER_SIZE + SL_MAX_PAYLOAD_SIZE + SL_CRC_SIZE)
/* COBS adds one byte per started 254-byte block, plus the 0x00 delimiter. */
#define SL_MAX_WIRE_SIZE (SL_MAX_FRAME_SIZE + SL_MAX_FRAME_SIZE / 254u + 2u)

/* Hello flags */
#define SL_HELLO_FLAG_BOOT 0x01u
#define SL_HELLO_FLAG_HW_QUADRATURE 0x02u

/* IMU flags */
#define SL_IMU_FLAG_MAG_FRESH 0x01u
#define SL_IMU_FLAG_GYRO_I2C_ERROR 0x02u
#define SL_IMU_FLAG_ACCEL_I2C_ERROR 0x04u
#define SL_IMU_FLAG_MAG_I2C_ERROR 0x08u

/* GY-80 addresses, IDs and the default register values the firmware writes
 * (the L3G4200D, ADXL345 and HMC5883L datasheets; docs/sensor-link-protocol.md; must match
 * config/sensor_link.yaml). */
#define SL_L3G_ADDR 0x69u
#define SL_ADXL_ADDR 0x53u
#define SL_HMC_ADDR 0x1Eu
#define SL_L3G_WHO_AM_I 0xD3u
#define SL_ADXL_DEVID 0xE5u
#define SL_L3G_CTRL_REG1 0x6Fu  /* ODR 200 Hz, cut-off 50 Hz, normal mode, XYZ on */
#define SL_L3G_CTRL_REG4 0x80u  /* BDU = 1, little-endian, +-250 dps */
#define SL_ADXL_BW_RATE 0x0Bu   /* 200 Hz */
#define SL_ADXL_DATA_FORMAT 0x08u /* FULL_RES, right-justified, +-2 g */
#define SL_ADXL_POWER_CTL 0x08u /* Measure */
#define SL_HMC_CRA 0x18u        /* 1 sample averaged, 75 Hz, normal bias */
#define SL_HMC_CRB 0x20u        /* gain 1090 LSB/gauss */
#define SL_HMC_MODE 0x00u       /* continuous */
#define SL_COUNTS_PER_REV 4096u /* quadrature counts (x4) per wheel revolution */
#define SL_SAMPLE_PERIOD_US 5000u

uint16_t sl_crc16(const uint8_t *data, size_t len, uint16_t crc);

/* COBS-encode len bytes into out (capacity >= len + len / 254 + 1); returns bytes written.
 * No delimiter is appended. */
size_t sl_cobs_encode(const uint8_t *data, size_t len, uint8_t *out);

/* Build header + payload + CRC into frame (>= SL_MAX_FRAME_SIZE); returns the frame length. */
size_t sl_build_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                      size_t payload_len, uint8_t *frame);

/* Build a frame and COBS-encode it with the trailing 0x00 into wire (>= SL_MAX_WIRE_SIZE);
 * returns the number of bytes to send. */
size_t sl_encode_wire(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                      size_t payload_len, uint8_t *wire);

typedef struct {
  uint8_t gyro[6];   /* L3G4200D OUT_X_L .. OUT_Z_H as read (0x28 | 0x80, 6 bytes) */
  uint8_t accel[6];  /* ADXL345 DATAX0 .. DATAZ1 as read (0x32, 6 bytes) */
  uint8_t mag[6];    /* HMC5883L 0x03 .. 0x08 as read: X MSB, X LSB, Z MSB, Z LSB, Y MSB, Y LSB */
  uint8_t gyro_status; /* L3G4200D STATUS_REG (0x27) */
  uint8_t flags;       /* SL_IMU_FLAG_* */
} sl_imu_t;

typedef struct {
  uint8_t flags;
  uint8_t l3g_who_am_i, adxl_devid, hmc_id[3];
  uint8_t l3g_ctrl_reg1, l3g_ctrl_reg4, adxl_bw_rate, adxl_data_format;
  uint8_t hmc_cra, hmc_crb, hmc_mode;
  uint32_t counts_per_rev, imu_period_us, encoder_period_us;
} sl_hello_t;

typedef struct {
  uint32_t i2c_errors, loop_overruns, missed_quadrature[3], tx_dropped;
  uint16_t loop_time_mean_us, loop_time_max_us;
} sl_status_t;

/* Payload packers; each returns the payload size. */
size_t sl_pack_imu(const sl_imu_t *imu, uint8_t *payload);
size_t sl_pack_encoders(const int32_t counts[3], uint8_t *payload);
size_t sl_pack_hello(const sl_hello_t *hello, uint8_t *payload);
size_t sl_pack_status(const sl_status_t *status, uint8_t *payload);

#ifdef __cplusplus
}
#endif
#endif /* SENSOR_LINK_H */
