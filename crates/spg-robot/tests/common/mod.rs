//! Shared helpers of the robot-model tests: a seeded generator and test robots.
#![allow(dead_code)]

use spg_robot::RobotModel;

/// The project's LBR-IV description.
pub fn lbr4_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/lbr4/lbr4.urdf")
}

pub fn lbr4() -> RobotModel {
    RobotModel::from_urdf_file(lbr4_path(), "base_link", "tool_tip").expect("lbr4 loads")
}

/// SplitMix64: a tiny deterministic generator, enough for test configurations.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A joint vector inside the model's limits (±π for unlimited joints).
    pub fn config(&mut self, model: &RobotModel) -> Vec<f64> {
        model
            .joints()
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-std::f64::consts::PI);
                let hi = j.limits.upper.min(std::f64::consts::PI);
                self.uniform(lo, hi)
            })
            .collect()
    }
}

/// A chain that exercises what the LBR-IV does not: rotated joint origins, skewed axes,
/// continuous and prismatic joints, fixed joints between moving ones, a rotated inertial, a
/// branch that is not on the chain, and a fixed frame hung below the tip.
pub const TWISTED_URDF: &str = r#"<?xml version="1.0"?>
<robot name="twisted">
  <link name="world"/>
  <link name="base"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0.1 0.2 0.3"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.01 0.02 0.1" rpy="0.3 -0.2 0.5"/><mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.01"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0.4"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="10"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.1 0 0.0"/><mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="j2" type="continuous">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.3" rpy="1.0 0 0"/><axis xyz="0.3 1 0.2"/>
  </joint>
  <link name="l2b">
    <inertial><origin xyz="0 0.05 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j2_fixed" type="fixed">
    <parent link="l2"/><child link="l2b"/>
    <origin xyz="0.2 0 0" rpy="0 0.5 0"/>
  </joint>
  <link name="side_branch">
    <inertial><mass value="9.0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="side" type="revolute">
    <parent link="l2"/><child link="side_branch"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
  <link name="l3">
    <inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="l2b"/><child link="l3"/>
    <origin xyz="0 0.1 0.1" rpy="0 0 -0.7"/><axis xyz="1 0 1"/>
    <limit lower="-0.2" upper="0.3" velocity="0.5" effort="100"/>
  </joint>
  <link name="l4">
    <inertial><origin xyz="0 0.03 0.05"/><mass value="0.8"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.25" rpy="0.2 -0.3 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="2" effort="5"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="l4"/><child link="tip"/>
    <origin xyz="0.05 0.1 0.15" rpy="0.4 0 0"/>
  </joint>
  <link name="camera"/>
  <joint name="camera_joint" type="fixed">
    <parent link="tip"/><child link="camera"/>
    <origin xyz="0 0 0.05" rpy="0 1.5 0"/>
  </joint>
</robot>
"#;

pub fn twisted() -> RobotModel {
    RobotModel::from_urdf_str(TWISTED_URDF, "world", "tip").expect("twisted chain loads")
}
