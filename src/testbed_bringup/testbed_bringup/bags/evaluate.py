"""A bag's tracking metrics and plots, the same as the scenario command's.

The bag's messages go, in log order, through the same per-period join and metrics the graph
runner uses live (:class:`~testbed_bringup.period_join.TickJoiner`): the attitude from
``attitude/ground_truth`` when the bag has it (simulator runs), else from ``imu/data`` (the
hardware: the estimate is all there is), against the recorded ``attitude/reference``, with the
voltages of ``controller/voltage``. The period, transient and voltage limit come from the bag's
custom data (graph runs here record them) or are given.
"""
import time

from testbed_common.cdr.fields import CdrError

from testbed_bringup.run_in_process import RunResult
from testbed_bringup.period_join import TickJoiner
from .contract import resolve, TOPICS
from .reader import BagError

DEFAULT_TRANSIENT_S = 20.0


def _custom_float(bag, key):
    v = bag.custom_data.get(key)
    try:
        return float(v) if v is not None else None
    except ValueError as exc:
        raise BagError(bag.path, f'custom data {key}: {v!r} is not a number') from exc


def _period_from_stamps(bag, topic):
    stamps = []
    for _, _, msg in bag.messages([topic]):
        st = msg.header.stamp
        stamps.append(st.sec + st.nanosec * 1e-9)
        if len(stamps) > 200:
            break
    steps = sorted(b - a for a, b in zip(stamps, stamps[1:]) if b > a)
    if not steps:
        raise BagError(bag.path, f'cannot infer the control period from {topic}: give it '
                                 f'(testbed-evaluate --period S)')
    return steps[len(steps) // 2]


def evaluate(bag, period_s=None, transient_s=None, e_max_V=None, attitude='auto', record=True,
             namespace='', name=None, partial_ok=False):
    """:class:`~testbed_bringup.run_in_process.RunResult` of an opened bag.

    Args:
        attitude: 'truth', 'imu' or 'auto' (truth when the bag has it).
        record: keep the history for plots.
        partial_ok: evaluate what a damaged bag still holds (see the reader).
    """
    t0 = time.perf_counter()
    truth_t, imu_t = resolve('attitude/ground_truth', namespace), resolve('imu/data', namespace)
    ref_t, volt_t = resolve('attitude/reference', namespace), resolve('controller/voltage',
                                                                      namespace)
    if attitude == 'auto':
        attitude = 'truth' if truth_t in bag.topics else 'imu'
    att_t = truth_t if attitude == 'truth' else imu_t
    bag.require([att_t, ref_t, volt_t])
    period_s = (period_s or _custom_float(bag, 'testbed.period_s')
                or _period_from_stamps(bag, ref_t))
    if transient_s is None:
        transient_s = _custom_float(bag, 'testbed.transient_s')
    transient_s = DEFAULT_TRANSIENT_S if transient_s is None else transient_s
    e_max_V = e_max_V or _custom_float(bag, 'testbed.e_max_V')
    if e_max_V is None:
        raise BagError(bag.path, 'no voltage limit recorded (custom data testbed.e_max_V): give '
                                 'it (testbed-evaluate --e-max V)')
    join = TickJoiner(period_s, transient_s, e_max_V, record=record)
    handlers = {att_t: join.on_truth if attitude == 'truth' else join.on_imu,
                ref_t: join.on_ref, volt_t: join.vector_into('e_a'),
                resolve('wheels/state', namespace): join.on_wheels}
    if record:
        for topic, handler in ((resolve('controller/sliding_surface', namespace),
                                join.vector_into('s')),
                               (resolve('controller/inertia_estimate', namespace), join.on_J),
                               (resolve('controller/disturbance_estimate', namespace),
                                join.on_tau)):
            if topic in bag.topics:
                handlers[topic] = handler
        if resolve('controller/sliding_surface', namespace) not in bag.topics:
            join.required = tuple(f for f in join.required if f != 's')
    expected = {resolve(name, namespace): spec[0] for name, spec in TOPICS.items()}
    for topic in handlers:
        if topic in bag.topics and bag.topics[topic].msgtype != expected[topic]:
            raise BagError(bag.path, f'{topic} is {bag.topics[topic].msgtype}, not '
                                     f'{expected[topic]}')
    for topic, t_ns, raw in bag.messages([t for t in handlers if t in bag.topics],
                                         decode=False, partial_ok=partial_ok):
        try:
            handlers[topic](raw)          # the joiner reads the CDR, as the live monitor does
        except CdrError as exc:
            raise BagError(bag.path, f'{topic} message at {t_ns} ns: {exc}') from exc
    name = name or bag.custom_data.get('testbed.scenario') or bag.path.name
    result = RunResult(name, join.metrics.result(), join.rec.arrays() if join.rec else {},
                       time.perf_counter() - t0, join.metrics.n)
    result.metrics['bag'] = {'path': str(bag.path), 'attitude_from': att_t,
                             'periods_joined': join.metrics.n, 'periods_lost': join.skipped,
                             'period_s': period_s, 'e_max_V': e_max_V,
                             'problems': list(bag.problems)}
    return result
