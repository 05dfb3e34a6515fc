/* Minimal Arduino API declarations: lets g++ -fsyntax-only check testbed_sensors.ino on the host
 * (test/drivers/test_sensor_link_firmware.py). Not an implementation. SPDX-License-Identifier: Apache-2.0 */
#pragma once
struct SPISettings { SPISettings(unsigned long, int, int) {} };
struct SPIT { void begin(); void beginTransaction(SPISettings); uint8_t transfer(uint8_t); };
extern SPIT SPI;
