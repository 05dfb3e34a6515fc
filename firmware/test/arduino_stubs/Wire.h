/* Minimal Arduino API declarations: lets g++ -fsyntax-only check testbed_sensors.ino on the host
 * (test/drivers/test_sensor_link_firmware.py). Not an implementation. SPDX-License-Identifier: Apache-2.0 */
#pragma once
struct WireT { void begin(); void setClock(unsigned long); void beginTransmission(uint8_t); size_t write(uint8_t); uint8_t endTransmission(bool stop=true); uint8_t requestFrom(uint8_t, uint8_t); int read(); };
extern WireT Wire;
