"""The topics a testbed bag holds by default: the whole topic contract
(:data:`testbed_common.contract.TOPICS`), with message types and the QoS their publishers
offer. Names are relative, as in the contract; a bag stores them resolved (``/imu/data``, or
under a namespace).
"""
from testbed_common import contract
from testbed_common.contract import resolve, WHEEL_NAMES  # noqa: F401 (part of this API)

#: name -> (message type, offered QoS as :class:`~testbed_bringup.bags.qos.QosValues`)
TOPICS = {name: (t.type, t.offered()) for name, t in contract.TOPICS.items()}
