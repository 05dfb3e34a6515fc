/* Minimal Arduino API declarations: lets g++ -fsyntax-only check testbed_sensors.ino on the host
 * (test/drivers/test_sensor_link_firmware.py). Not an implementation. SPDX-License-Identifier: Apache-2.0 */
#pragma once
#include <stdint.h>
#include <stddef.h>
#include <string.h>
typedef bool boolean;
#define LOW 0
#define HIGH 1
#define OUTPUT 1
#define MSBFIRST 1
#define SPI_MODE0 0
extern volatile uint8_t PINK, DDRK, PORTK, PCMSK2, PCICR;
#define PCIE2 2
#define ISR(v) extern "C" void v(void)
uint32_t micros(void);
void noInterrupts(void); void interrupts(void);
void pinMode(uint8_t, uint8_t); void digitalWrite(uint8_t, uint8_t);
struct SerialT { void begin(unsigned long); int availableForWrite(); size_t write(const uint8_t*, size_t); size_t write(uint8_t); };
extern SerialT Serial;
