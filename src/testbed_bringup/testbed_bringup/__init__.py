"""testbed_bringup package."""
