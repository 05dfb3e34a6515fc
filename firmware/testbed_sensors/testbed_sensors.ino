/*
 * testbed_sensors.ino - reference firmware of the sensor microcontroller (protocol v1).
 *
 * Reads the GY-80 (L3G4200D gyro 0x69, ADXL345 accelerometer 0x53, HMC5883L magnetometer 0x1E)
 * over I2C and three quadrature wheel encoders, and streams COBS frames (docs/
 * sensor-link-protocol.md) to the PC: one 0x00 and a BOOT hello at start-up, then every
 * SL_SAMPLE_PERIOD_US an IMU frame and an encoder frame with the same micros() timestamp, and
 * once per second a hello and a status frame. The MCU never reads from the PC.
 *
 * Build: the framing code is portable C in firmware/lib (also compiled and tested on the host).
 *   arduino-cli compile --fqbn arduino:avr:mega --library firmware/lib firmware/testbed_sensors
 * or copy/symlink firmware/lib/sensor_link.{c,h} next to this sketch for the Arduino IDE.
 * Flash: arduino-cli upload -p /dev/ttyACM0 --fqbn arduino:avr:mega firmware/testbed_sensors
 *
 * Encoder counting (docs/hardware-setup.md): interrupt decoding on an 8-bit AVR costs a few microseconds
 * per edge; reaction wheels produce CPR x 4 x rev/s edges (4096 counts/rev at 6000 rpm =
 * 410 k edges/s per wheel), far beyond what any ISR can follow. RECOMMENDED: hardware
 * quadrature counters - LS7366R SPI counters (SL_ENCODER_BACKEND_LS7366R below), or a board
 * with a counting peripheral (ESP32 PCNT with the glitch filter tuned, Teensy 4 ENC/QuadTimer).
 * The pin-change-interrupt backend (Mega 2560 port K, A8..A13) is for slow wheels and bench
 * tests; it counts illegal transitions (both channels changed: an edge was missed) per wheel
 * and reports them in the status frame. Counts are copied with interrupts disabled, so a
 * 32-bit count is never torn (the classic +-255 spike on AVR).
 *
 * SPDX-License-Identifier: Apache-2.0
 */
#include <Arduino.h>
#include <Wire.h>

#include "sensor_link.h"

#define SL_BAUD 250000UL  /* exact on 16 MHz AVR; native USB boards ignore it */
#define SL_ENCODER_BACKEND_PCINT 1
#define SL_ENCODER_BACKEND_LS7366R 2
#ifndef SL_ENCODER_BACKEND
#define SL_ENCODER_BACKEND SL_ENCODER_BACKEND_PCINT
#endif
#define SL_MAG_PERIOD_US 13333UL  /* HMC5883L 75 Hz: read by time (clones lack a working RDY) */
#define SL_PERIODIC_US 1000000UL

/* ---------------------------------------------------------------- encoders */
static int32_t enc_count[3];
static uint32_t enc_missed[3];

#if SL_ENCODER_BACKEND == SL_ENCODER_BACKEND_PCINT
/* Index = previous AB << 2 | new AB (A = bit 0). 2 marks an illegal (missed) transition. */
static const int8_t QDEC[16] = {0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0};
static volatile uint8_t enc_prev;

#if defined(__AVR_ATmega2560__)
ISR(PCINT2_vect)
{
  uint8_t s = PINK;
  uint8_t i;
  for (i = 0; i < 3; ++i) {
    uint8_t now = (s >> (2 * i)) & 0x03;
    uint8_t was = (enc_prev >> (2 * i)) & 0x03;
    int8_t d = QDEC[(was << 2) | now];
    if (d == 2) {
      ++enc_missed[i];
    } else {
      enc_count[i] += d;
    }
  }
  enc_prev = s;
}
#endif

static void encoders_begin(void)
{
#if defined(__AVR_ATmega2560__)
  DDRK &= (uint8_t)~0x3F;  /* A8..A13 inputs */
  PORTK |= 0x3F;           /* pull-ups (open-collector encoders) */
  enc_prev = PINK;
  PCMSK2 |= 0x3F;          /* PCINT16..21 */
  PCICR |= (1 << PCIE2);
#else
#error "PCINT encoder backend implemented for the ATmega2560; use SL_ENCODER_BACKEND_LS7366R"
#endif
}

static void encoders_read(int32_t out[3], uint32_t missed[3])
{
  uint8_t i;
  noInterrupts();  /* no torn 32-bit reads */
  for (i = 0; i < 3; ++i) {
    out[i] = enc_count[i];
    missed[i] = enc_missed[i];
  }
  interrupts();
}
#define SL_HW_QUADRATURE 0

#elif SL_ENCODER_BACKEND == SL_ENCODER_BACKEND_LS7366R
#include <SPI.h>
/* LS7366R instruction register: op (00 CLR, 01 RD, 10 WR, 11 LOAD) << 6 | reg << 3 */
#define LS_WR_MDR0 0x88
#define LS_WR_MDR1 0x90
#define LS_CLR_CNTR 0x20
#define LS_LOAD_OTR 0xE8
#define LS_RD_OTR 0x68
static const uint8_t LS_CS[3] = {10, 9, 8};

static void ls_cmd(uint8_t cs, uint8_t op, int n, uint8_t value)
{
  digitalWrite(cs, LOW);
  SPI.transfer(op);
  if (n) {
    SPI.transfer(value);
  }
  digitalWrite(cs, HIGH);
}

static void encoders_begin(void)
{
  uint8_t i;
  SPI.begin();
  SPI.beginTransaction(SPISettings(4000000, MSBFIRST, SPI_MODE0));
  for (i = 0; i < 3; ++i) {
    pinMode(LS_CS[i], OUTPUT);
    digitalWrite(LS_CS[i], HIGH);
    ls_cmd(LS_CS[i], LS_WR_MDR0, 1, 0x03);  /* x4 quadrature, free-running, no index */
    ls_cmd(LS_CS[i], LS_WR_MDR1, 1, 0x00);  /* 4-byte counter, counting enabled */
    ls_cmd(LS_CS[i], LS_CLR_CNTR, 0, 0);
  }
}

static void encoders_read(int32_t out[3], uint32_t missed[3])
{
  uint8_t i, b;
  for (i = 0; i < 3; ++i) {
    ls_cmd(LS_CS[i], LS_LOAD_OTR, 0, 0);  /* latch CNTR into OTR (microseconds apart) */
  }
  for (i = 0; i < 3; ++i) {
    uint32_t v = 0;
    digitalWrite(LS_CS[i], LOW);
    SPI.transfer(LS_RD_OTR);
    for (b = 0; b < 4; ++b) {
      v = (v << 8) | SPI.transfer(0x00);
    }
    digitalWrite(LS_CS[i], HIGH);
    out[i] = (int32_t)v;
    missed[i] = 0;  /* the counter chip does not report missed transitions */
  }
}
#define SL_HW_QUADRATURE 1
#endif

/* ---------------------------------------------------------------- I2C */
static uint32_t i2c_errors;

static bool i2c_write(uint8_t addr, uint8_t reg, uint8_t value)
{
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(value);
  if (Wire.endTransmission() != 0) {
    ++i2c_errors;
    return false;
  }
  return true;
}

static bool i2c_read(uint8_t addr, uint8_t reg, uint8_t *buf, uint8_t n)
{
  uint8_t i;
  Wire.beginTransmission(addr);
  Wire.write(reg);
  if (Wire.endTransmission(false) != 0 || Wire.requestFrom(addr, n) != n) {
    ++i2c_errors;
    return false;
  }
  for (i = 0; i < n; ++i) {
    buf[i] = (uint8_t)Wire.read();
  }
  return true;
}

/* ---------------------------------------------------------------- frames */
static uint16_t seq;
static uint32_t tx_dropped;
static uint8_t payload[SL_MAX_PAYLOAD_SIZE];
static uint8_t wire_buf[SL_MAX_WIRE_SIZE];
static sl_hello_t hello;

static void send(uint8_t type, uint32_t t_us, size_t payload_len)
{
  size_t n = sl_encode_wire(type, seq, t_us, payload, payload_len, wire_buf);
  seq++;  /* a dropped frame still uses its number: the PC sees the gap */
  if ((size_t)Serial.availableForWrite() < n) {
    ++tx_dropped;  /* never block the sample loop on a slow or absent reader */
    return;
  }
  Serial.write(wire_buf, n);
}

static void init_chips(void)
{
  /* L3G4200D: CTRL_REG4 first (BDU, little-endian, full scale), then power up (REG1). */
  i2c_read(SL_L3G_ADDR, 0x0F, &hello.l3g_who_am_i, 1);
  i2c_write(SL_L3G_ADDR, 0x23, SL_L3G_CTRL_REG4);
  i2c_write(SL_L3G_ADDR, 0x20, SL_L3G_CTRL_REG1);
  /* ADXL345: rate, format, then Measure. */
  i2c_read(SL_ADXL_ADDR, 0x00, &hello.adxl_devid, 1);
  i2c_write(SL_ADXL_ADDR, 0x2C, SL_ADXL_BW_RATE);
  i2c_write(SL_ADXL_ADDR, 0x31, SL_ADXL_DATA_FORMAT);
  i2c_write(SL_ADXL_ADDR, 0x2D, SL_ADXL_POWER_CTL);
  /* HMC5883L: CRA, CRB (the first sample after a gain change uses the old gain), continuous. */
  i2c_read(SL_HMC_ADDR, 0x0A, hello.hmc_id, 3);
  i2c_write(SL_HMC_ADDR, 0x00, SL_HMC_CRA);
  i2c_write(SL_HMC_ADDR, 0x01, SL_HMC_CRB);
  i2c_write(SL_HMC_ADDR, 0x02, SL_HMC_MODE);
  /* Read back what the chips hold: the hello reports the real configuration. */
  i2c_read(SL_L3G_ADDR, 0x20, &hello.l3g_ctrl_reg1, 1);
  i2c_read(SL_L3G_ADDR, 0x23, &hello.l3g_ctrl_reg4, 1);
  i2c_read(SL_ADXL_ADDR, 0x2C, &hello.adxl_bw_rate, 1);
  i2c_read(SL_ADXL_ADDR, 0x31, &hello.adxl_data_format, 1);
  i2c_read(SL_HMC_ADDR, 0x00, &hello.hmc_cra, 1);
  i2c_read(SL_HMC_ADDR, 0x01, &hello.hmc_crb, 1);
  i2c_read(SL_HMC_ADDR, 0x02, &hello.hmc_mode, 1);
  hello.counts_per_rev = SL_COUNTS_PER_REV;
  hello.imu_period_us = SL_SAMPLE_PERIOD_US;
  hello.encoder_period_us = SL_SAMPLE_PERIOD_US;
}

static void send_hello(uint32_t t_us, bool boot)
{
  hello.flags = (boot ? SL_HELLO_FLAG_BOOT : 0) | (SL_HW_QUADRATURE ? SL_HELLO_FLAG_HW_QUADRATURE : 0);
  send(SL_MSG_HELLO, t_us, sl_pack_hello(&hello, payload));
}

/* ---------------------------------------------------------------- main loop */
static uint32_t next_sample_us, last_mag_us, last_periodic_us;
static uint32_t loop_overruns, loop_sum_us, loop_n;
static uint16_t loop_max_us;
static sl_imu_t imu;

void setup()
{
  Serial.begin(SL_BAUD);
  Wire.begin();
  Wire.setClock(400000UL);  /* ADXL345: 200 Hz ODR needs >= 100 kHz I2C */
  encoders_begin();
  init_chips();
  Serial.write((uint8_t)0x00);  /* delimiter: the PC's parser syncs before the first hello */
  next_sample_us = micros();
  last_periodic_us = next_sample_us;
  send_hello(next_sample_us, true);
}

void loop()
{
  uint32_t now = micros();
  int32_t counts[3];
  uint32_t missed[3];
  uint8_t buf[7];
  uint32_t took;
  if ((int32_t)(now - next_sample_us) < 0) {
    return;
  }
  if ((int32_t)(now - next_sample_us) > (int32_t)SL_SAMPLE_PERIOD_US) {
    ++loop_overruns;  /* a whole period late: skip, do not burst */
    next_sample_us = now;
  }
  next_sample_us += SL_SAMPLE_PERIOD_US;

  encoders_read(counts, missed);
  imu.flags = 0;
  /* STATUS_REG + OUT_X_L .. OUT_Z_H in one auto-increment read (MSB of sub-address set). */
  if (i2c_read(SL_L3G_ADDR, 0x27 | 0x80, buf, 7)) {
    imu.gyro_status = buf[0];
    memcpy(imu.gyro, buf + 1, 6);
  } else {
    imu.flags |= SL_IMU_FLAG_GYRO_I2C_ERROR;
  }
  if (!i2c_read(SL_ADXL_ADDR, 0x32, imu.accel, 6)) {
    imu.flags |= SL_IMU_FLAG_ACCEL_I2C_ERROR;
  }
  if (now - last_mag_us >= SL_MAG_PERIOD_US) {
    last_mag_us = now;
    /* All six registers in one read (the chip locks them until then), X-Z-Y big-endian. */
    if (i2c_read(SL_HMC_ADDR, 0x03, imu.mag, 6)) {
      imu.flags |= SL_IMU_FLAG_MAG_FRESH;
    } else {
      imu.flags |= SL_IMU_FLAG_MAG_I2C_ERROR;
    }
  }
  send(SL_MSG_IMU, now, sl_pack_imu(&imu, payload));
  send(SL_MSG_ENCODERS, now, sl_pack_encoders(counts, payload));

  if (now - last_periodic_us >= SL_PERIODIC_US) {
    sl_status_t st;
    last_periodic_us = now;
    send_hello(now, false);
    st.i2c_errors = i2c_errors;
    st.loop_overruns = loop_overruns;
    st.missed_quadrature[0] = missed[0];
    st.missed_quadrature[1] = missed[1];
    st.missed_quadrature[2] = missed[2];
    st.tx_dropped = tx_dropped;
    st.loop_time_mean_us = (uint16_t)(loop_n ? loop_sum_us / loop_n : 0);
    st.loop_time_max_us = loop_max_us;
    send(SL_MSG_STATUS, now, sl_pack_status(&st, payload));
    loop_sum_us = 0;
    loop_n = 0;
    loop_max_us = 0;
  }
  took = micros() - now;
  loop_sum_us += took;
  ++loop_n;
  if (took > loop_max_us) {
    loop_max_us = (uint16_t)(took > 0xFFFF ? 0xFFFF : took);
  }
}
