"""Attitude estimation from the GY-80 (pure core, no rclpy).

* :mod:`.triad` - TRIAD attitude from two vector pairs (start-up / re-initialisation).
* :mod:`.mekf` - multiplicative EKF with gyro-bias estimation (the estimator node's core).
* :mod:`.baseline` - the ``ahrs`` package's Madgwick filter behind the same interface.
"""
