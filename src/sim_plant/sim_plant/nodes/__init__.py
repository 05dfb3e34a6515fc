"""ROS 2 nodes of sim_plant (thin rclpy wrappers; the logic is in sim_plant.plant_runtime)."""
