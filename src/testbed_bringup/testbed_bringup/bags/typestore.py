"""The Jazzy type store (message definitions and RIHS01 type hashes of ROS 2 Jazzy)."""
from functools import lru_cache


@lru_cache(maxsize=1)
def jazzy():
    """rosbags' ROS 2 Jazzy type store. Pinned: ``Stores.LATEST`` is a newer distribution,
    whose type hashes a Jazzy ``ros2 bag play`` would not accept for every type.
    """
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)
