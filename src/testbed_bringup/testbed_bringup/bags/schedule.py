"""The player's timing and selection, free of ROS.

A bag's messages, in log-time order, become a :class:`Schedule`: each one gets the topic it is
published on (after selection and remapping) and its due time relative to the start of
playback, ``(t_log - t_first) / rate``; ``rate=None`` plays as fast as possible (every message
due at 0).
"""
from dataclasses import dataclass


class ScheduleError(ValueError):
    """A bad selection or remapping (names the topic or the rule)."""


def parse_remaps(rules, known):
    """``['/a:=/b', ...]`` -> {from: to}; every ``from`` must be a topic of the bag."""
    out = {}
    for rule in rules or ():
        if ':=' not in rule:
            raise ScheduleError(f'remapping {rule!r}: expected FROM:=TO')
        src, dst = (s.strip() for s in rule.split(':=', 1))
        src = src if src.startswith('/') else '/' + src
        dst = dst if dst.startswith('/') else '/' + dst
        if src not in known:
            raise ScheduleError(f'remapping {rule!r}: the bag has no topic {src}')
        out[src] = dst
    return out


@dataclass
class Schedule:
    """``items``: (due s from the start, output topic, bag topic, payload), sorted by due time;
    ``t0_ns``: log time of the first message.
    """

    items: list
    t0_ns: int
    rate: float

    @property
    def duration_s(self):
        return self.items[-1][0] if self.items else 0.0


def build(messages, rate=1.0, topics=None, remaps=None):
    """A :class:`Schedule` of ``messages`` [(bag topic, log ns, payload)] in log order.

    Args:
        rate: playback rate factor (> 0), or None for as fast as possible.
        topics: bag topics to play (None: all).
        remaps: {bag topic: published topic}.
    """
    if rate is not None and not rate > 0.0:
        raise ScheduleError(f'rate must be > 0, got {rate}')
    remaps = remaps or {}
    wanted = None if topics is None else set(topics)
    chosen = [(t, topic, data) for topic, t, data in messages
              if wanted is None or topic in wanted]
    if not chosen:
        return Schedule([], 0, rate)
    chosen.sort(key=lambda m: m[0])              # stable: equal times keep bag order
    t0 = chosen[0][0]
    scale = 0.0 if rate is None else 1e-9 / rate
    items = [((t - t0) * scale, remaps.get(topic, topic), topic, data)
             for t, topic, data in chosen]
    return Schedule(items, t0, rate)
