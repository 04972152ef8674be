//! The scene's joints in a robot's joint-state messages, matched by name (the gripper's and
//! other joints ignored).

/// The scene's joints in a joint-state message: where each is, by name.
#[derive(Clone, Debug, Default)]
pub(crate) struct NameMap {
    /// The message's names the map was built for.
    pub(crate) names: Vec<String>,
    /// The message's index of each scene joint.
    pub(crate) index: Vec<usize>,
}

impl NameMap {
    /// Maps `joints` into `names`, or says which are missing.
    pub(crate) fn build(joints: &[String], names: &[String]) -> Result<NameMap, Vec<String>> {
        let mut index = Vec::with_capacity(joints.len());
        let mut missing = Vec::new();
        for j in joints {
            match names.iter().position(|n| n == j) {
                Some(i) => index.push(i),
                None => missing.push(j.clone()),
            }
        }
        if missing.is_empty() {
            Ok(NameMap {
                names: names.to_vec(),
                index,
            })
        } else {
            Err(missing)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::NameMap;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn joints_are_found_by_name_whatever_the_order() {
        let scene = names(&["j1", "j2", "j3"]);
        let m = NameMap::build(&scene, &names(&["finger", "j3", "j1", "j2"])).unwrap();
        assert_eq!(m.index, vec![2, 3, 1]);
        let missing = NameMap::build(&scene, &names(&["j1", "joint_2", "j3"])).unwrap_err();
        assert_eq!(missing, names(&["j2"]));
    }
}
