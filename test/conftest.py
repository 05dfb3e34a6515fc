"""Puts test/ on sys.path for the cross-package helpers (``faults.fault_graph``)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
