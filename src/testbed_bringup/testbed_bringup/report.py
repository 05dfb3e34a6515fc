"""The metrics table printed by the scenario command and the main job."""
from .metrics import AXES


def _fmt_time(v):
    return '  never' if v is None else f'{v:7.2f}'


def table(rows):
    """Text table of (name, metrics) pairs: one line per scenario and axis."""
    head = (f'{"scenario":26s} {"axis":5s} {"RMS all":>9s} {"RMS t>=T":>9s} {"<1deg s":>7s} '
            f'{"<0.1deg s":>9s} {"peak V":>7s} {"sat %":>6s} {"peak W rad/s":>12s}')
    lines = [head, '-' * len(head)]
    for name, m in rows:
        for i, axis in enumerate(AXES):
            a = m['axes'][axis]
            lines.append(
                f'{name if i == 0 else "":26s} {axis:5s} {a["rms_deg"]:9.4f} '
                f'{a["rms_after_transient_deg"]:9.4f} {_fmt_time(a["settle_1deg_s"])} '
                f'{_fmt_time(a["settle_0p1deg_s"]):>9s} {a["peak_voltage_V"]:7.2f} '
                f'{100 * a["saturation_fraction"]:6.2f} {a["peak_wheel_speed_rad_s"]:12.2f}')
    lines.append(f'RMS in degrees (3-2-1 Euler-angle errors); "RMS t>=T" after the transient '
                 f'(T = {rows[0][1]["transient_s"]:g} s); <1deg / <0.1deg: time after which '
                 f'the error stays below.' if rows else '')
    return '\n'.join(lines)


def table1(rows):
    """The paper's Table 1 layout: one line per run, RMS Euler-angle error after the transient
    per axis (degrees), side by side.
    """
    head = f'{"run":40s} {"roll":>8s} {"pitch":>8s} {"yaw":>8s}'
    lines = ['RMS error for t >= T, degrees (Table 1)', head, '-' * len(head)]
    for name, m in rows:
        a = m['axes']
        lines.append(f'{name[:40]:40s} ' + ' '.join(f'{a[x]["rms_after_transient_deg"]:8.4f}'
                                                    for x in AXES))
    return '\n'.join(lines)
