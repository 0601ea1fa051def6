//! The simulated world: the robot, the platform clock and the sensor schedule.
