//! The vehicle plant: parameters, kinematics, kinetics, actuators and ocean current (MODEL §1).
