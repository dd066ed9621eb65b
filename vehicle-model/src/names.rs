//! FMI variable names used in error messages, so that the FMU layer and this
//! crate agree on what a user sees. Station indices are 1-based.

pub const BODY_MASS: &str = "body.mass";
pub const BODY_IY: &str = "body.Iy";
pub const BODY_IX: &str = "body.Ix";
pub const GRAVITY: &str = "gravity";
pub const TRAVEL_LIMIT: &str = "suspension.travelLimit";
pub const LOAD_RATIO: &str = "load.ratio";
pub const LOAD_TIME: &str = "load.time";
pub const LOAD_X: &str = "load.x";
pub const LOAD_Y: &str = "load.y";
pub const ROAD_SOURCE: &str = "road.source";
pub const ROAD_SEED: &str = "road.seed";
pub const ROAD_SPEED: &str = "road.speed";
pub const ROAD_GQ: &str = "road.Gq";
pub const ROAD_N0: &str = "road.n0";
pub const ROAD_NC: &str = "road.nc";
pub const ROAD_CORRELATION: &str = "road.correlation";
pub const ROAD_NOISE_INTENSITY: &str = "road.noiseIntensity";
pub const ROAD_SAMPLE_STEP: &str = "road.sampleStep";
pub const ROAD_PROFILE_START: &str = "road.profile.start";
pub const ROAD_PROFILE_LENGTH: &str = "road.profile.length";
pub const ROAD_PROFILE_HEIGHT: &str = "road.profile.height";
pub const ROAD_PROFILE_SIDE: &str = "road.profile.side";
pub const SOLVER_STEP: &str = "solver.step";
pub const START_TIME: &str = "startTime";

/// Name of a [`crate::StationParams`] field of station `index` (0-based) as
/// an FMI parameter: `lx, ly, ka, ca, eps, cb, cc` live under
/// `suspension[i]`, `mu` is `wheel[i].mass`, `kw, cw` live under `tire[i]`.
pub fn station(index: usize, field: &str) -> String {
    let i = index + 1;
    match field {
        "mu" => format!("wheel[{i}].mass"),
        "kw" | "cw" => format!("tire[{i}].{field}"),
        _ => format!("suspension[{i}].{field}"),
    }
}

/// FMI name of state `k` of [`crate::Plant::state`].
pub fn state(k: usize) -> String {
    match k {
        0 => "body.z".into(),
        1 => "body.pitch".into(),
        2 => "body.roll".into(),
        3..=6 => format!("wheel[{}].z", k - 2),
        7 => "body.vz".into(),
        8 => "body.pitchRate".into(),
        9 => "body.rollRate".into(),
        10..=13 => format!("wheel[{}].vz", k - 9),
        _ => format!("state[{k}]"),
    }
}

pub fn actuator_force(index: usize) -> String {
    format!("actuator[{}].force", index + 1)
}

pub fn deflection(index: usize) -> String {
    format!("suspension[{}].deflection", index + 1)
}

pub fn road_input_z(index: usize) -> String {
    format!("roadInput[{}].z", index + 1)
}

pub fn road_input_vz(index: usize) -> String {
    format!("roadInput[{}].vz", index + 1)
}

#[cfg(test)]
mod tests {
    #[test]
    fn names() {
        assert_eq!(super::station(1, "ka"), "suspension[2].ka");
        assert_eq!(super::station(0, "mu"), "wheel[1].mass");
        assert_eq!(super::station(3, "kw"), "tire[4].kw");
        assert_eq!(super::state(0), "body.z");
        assert_eq!(super::state(5), "wheel[3].z");
        assert_eq!(super::state(12), "wheel[3].vz");
        assert_eq!(super::actuator_force(3), "actuator[4].force");
    }
}
