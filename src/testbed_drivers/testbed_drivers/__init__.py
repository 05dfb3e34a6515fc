"""testbed_drivers package."""
