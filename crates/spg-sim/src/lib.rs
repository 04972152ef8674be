//! The simulated IFC robot ("IFC-robot block" of the paper's Fig. 2): a rapier3d multibody
//! LBR-IV whose joints are spring-damper motors, gravity compensated, in contact with a table and
//! obstacles. It takes set-points `q_v` and returns the joint state.
//!
//! Not built yet. It may depend on rapier3d, rapier3d-urdf, parry3d and the robot model; it
//! must not depend on the set-point generator or the recorder.
