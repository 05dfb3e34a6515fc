# refused: key=wheel_channels rule=each (address, channel) once
# sabertooth_driver with config/sabertooth.yaml's values and one fault: wheels x and y both on address 128 channel M1.
/**/sabertooth_driver:
  ros__parameters:
    port: /dev/testbed_sabertooth      # udev symlink (docs/hardware-setup.md); required
    baud: 115200                       # 2400, 9600, 19200, 38400 or 115200; = DEScribe
    protocol: packet_crc               # packet_crc | packet_checksum | legacy
    # Wheel order x, y, z -> driver address (DIP 5 ON = 128, OFF = 129) and channel M1/M2.
    wheel_addresses: [128, 128, 129]
    wheel_channels: [1, 1, 1]
    wheel_signs: [1.0, 1.0, 1.0]       # -1.0 flips a motor wired the other way round
    voltage_limit_v: 12.0              # commands clamped to +-12 V (motor rating); > 0, <= 33.6;
    #                                    read-only: the controller's e_max_V is set to it
    compensation_mode: battery         # battery (Get battery read-back) | fixed
    fixed_compensation_v: 24.0         # used when compensation_mode = fixed (= DEScribe)
    min_battery_v: 6.0                 # battery read-backs below this are not trusted
    rate_hz: 100.0                     # command stream rate
    command_timeout_s: 0.25            # host watchdog: older commands -> 0 V; settable at run time
    serial_timeout_s: 0.1              # Sabertooth's own timeout, set at every (re)connect
    telemetry_period_s: 1.0            # battery / current / temperature read-back period
    reconnect_initial_s: 0.2           # reconnect back-off: 0.2, 0.4, 0.8 ... 2.0 s
    reconnect_max_s: 2.0
    diagnostics_period_s: 1.0
