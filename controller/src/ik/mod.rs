//! Inverse kinematics solvers (Moore-Penrose, weighted, task priority, pseudokinematic).
