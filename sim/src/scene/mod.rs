//! The eight kinds of scene of the paper, generated deterministically from a seed, each with
//! a flight path through its free space; and scenes made from imported point-cloud maps.

mod building;
mod forest;
pub mod mesh;
mod planned_path;
mod subway;
mod tubes;
mod tunnels;
mod walkway;

use glam::DVec3;

use crate::import::PointMap;
use crate::raycast::{Geometry, GeometryError, Primitive};
use crate::SimRng;

/// A kind of scene of the paper's simulation dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SceneKind {
    LavaTube,
    Cave,
    LongRoadTunnel,
    RoadTunnel,
    Subway,
    Building,
    Walkway,
    Forest,
}

impl SceneKind {
    pub const ALL: [SceneKind; 8] = [
        SceneKind::LavaTube,
        SceneKind::Cave,
        SceneKind::LongRoadTunnel,
        SceneKind::RoadTunnel,
        SceneKind::Subway,
        SceneKind::Building,
        SceneKind::Walkway,
        SceneKind::Forest,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SceneKind::LavaTube => "lava-tube",
            SceneKind::Cave => "cave",
            SceneKind::LongRoadTunnel => "long-road-tunnel",
            SceneKind::RoadTunnel => "road-tunnel",
            SceneKind::Subway => "subway",
            SceneKind::Building => "building",
            SceneKind::Walkway => "walkway",
            SceneKind::Forest => "forest",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The flight of the paper's sequence: (path length m, mean speed m/s).
    pub fn paper_flight(self) -> (f64, f64) {
        match self {
            SceneKind::LavaTube => (275.0, 2.3),
            SceneKind::Cave => (552.0, 2.5),
            SceneKind::LongRoadTunnel => (2207.0, 7.05),
            SceneKind::RoadTunnel => (158.0, 2.4),
            SceneKind::Subway => (335.0, 2.2),
            SceneKind::Building => (661.0, 2.2),
            SceneKind::Walkway => (962.0, 1.0),
            SceneKind::Forest => (1107.0, 2.7),
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            SceneKind::LavaTube => "sinuous lava tube, rough walls, flat rubble floor",
            SceneKind::Cave => "karst cave: narrow passages, chambers with pillars",
            SceneKind::LongRoadTunnel => "2.2 km road tunnel, nearly featureless along its axis: cabinets, signs, cross-passages",
            SceneKind::RoadTunnel => "short box-section road tunnel with lamps, fans and signs",
            SceneKind::Subway => "metro tunnels either side of a station hall with pillars and platforms",
            SceneKind::Building => "office floor: ring corridor, rooms behind doors",
            SceneKind::Walkway => "covered walkway on pillars, open sides, buildings and trees around",
            SceneKind::Forest => "forest floor, trunks, canopy and shrubs",
        }
    }
}

/// Geometry to cast rays against, and a flight path through its free space.
pub struct Scene {
    pub name: String,
    pub geometry: Geometry,
    /// The flight's centre line, in flight order (m, world frame, z up).
    pub path: Vec<DVec3>,
    /// Mean flight speed (m/s).
    pub speed: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("unknown scene {name:?} (known: {known})")]
    Unknown { name: String, known: String },
    #[error("scene {scene}: {source}")]
    Geometry {
        scene: String,
        #[source]
        source: GeometryError,
    },
    #[error("scene {scene}: the flight path is blocked between waypoints {index} and {} ({from:?} -> {to:?})", index + 1)]
    PathBlocked {
        scene: String,
        index: usize,
        from: DVec3,
        to: DVec3,
    },
    #[error("scene {scene}: {reason}")]
    Invalid { scene: String, reason: String },
}

/// Primitives and a flight path, before the geometry is built.
pub(crate) struct SceneParts {
    pub primitives: Vec<Primitive>,
    pub planes: Vec<(DVec3, DVec3)>,
    pub path: Vec<DVec3>,
}

impl Scene {
    /// One of the paper's scenes; the same seed gives the same scene.
    pub fn generate(kind: SceneKind, seed: u64) -> Result<Scene, SceneError> {
        let mut rng = SimRng::new(seed).fork(kind as u64 + 1);
        let (length, speed) = kind.paper_flight();
        let parts = match kind {
            SceneKind::LavaTube => tubes::lava_tube(&mut rng, length),
            SceneKind::Cave => tubes::cave(&mut rng, length),
            SceneKind::LongRoadTunnel => tunnels::long_road_tunnel(&mut rng, length),
            SceneKind::RoadTunnel => tunnels::road_tunnel(&mut rng, length),
            SceneKind::Subway => subway::subway(&mut rng, length),
            SceneKind::Building => building::building(&mut rng, length),
            SceneKind::Walkway => walkway::walkway(&mut rng, length),
            SceneKind::Forest => forest::forest(&mut rng, length),
        };
        let path = densify(&truncate_path(&parts.path, length), 0.5);
        Self::assemble(kind.name(), parts.primitives, parts.planes, path, speed)
    }

    /// By name (`SceneKind::name`).
    pub fn by_name(name: &str, seed: u64) -> Result<Scene, SceneError> {
        let kind = SceneKind::from_name(name).ok_or_else(|| SceneError::Unknown {
            name: name.to_string(),
            known: SceneKind::ALL.map(|k| k.name()).join(", "),
        })?;
        Self::generate(kind, seed)
    }

    /// A scene from a real map: each point becomes a disk (surfel) facing along the local
    /// normal of its neighbours, with a radius that closes the gaps between them.
    pub fn from_point_map(
        name: &str,
        map: &PointMap,
        path: Vec<DVec3>,
        speed: f64,
    ) -> Result<Scene, SceneError> {
        let primitives = crate::scene::surfels::surfels(&map.points);
        Self::assemble(name, primitives, Vec::new(), path, speed)
    }

    fn assemble(
        name: &str,
        primitives: Vec<Primitive>,
        planes: Vec<(DVec3, DVec3)>,
        path: Vec<DVec3>,
        speed: f64,
    ) -> Result<Scene, SceneError> {
        if path.len() < 2 {
            return Err(SceneError::Invalid {
                scene: name.to_string(),
                reason: "a flight path needs at least two points".to_string(),
            });
        }
        if !(speed > 0.0 && speed.is_finite()) {
            return Err(SceneError::Invalid {
                scene: name.to_string(),
                reason: format!("flight speed must be positive, got {speed}"),
            });
        }
        let geometry =
            Geometry::with_planes(primitives, planes).map_err(|source| SceneError::Geometry {
                scene: name.to_string(),
                source,
            })?;
        for (index, pair) in path.windows(2).enumerate() {
            if !geometry.segment_is_free(pair[0], pair[1]) {
                return Err(SceneError::PathBlocked {
                    scene: name.to_string(),
                    index,
                    from: pair[0],
                    to: pair[1],
                });
            }
        }
        Ok(Scene {
            name: name.to_string(),
            geometry,
            path,
            speed,
        })
    }

    /// Points on every surface, about one per `spacing` squared metres (for export and
    /// pictures); planes are sampled within `plane_extent` metres of the path.
    pub fn sample_points(&self, spacing: f64, seed: u64) -> Vec<DVec3> {
        let mut rng = SimRng::new(seed);
        let per_area = 1.0 / (spacing * spacing);
        let mut points = Vec::new();
        for primitive in self.geometry.primitives() {
            let expected = primitive.area() * per_area;
            let mut n = expected.floor() as usize;
            if rng.uniform() < expected.fract() {
                n += 1;
            }
            for _ in 0..n {
                points.push(primitive.sample(rng.uniform(), rng.uniform()));
            }
        }
        points
    }

    pub fn path_length(&self) -> f64 {
        self.path.windows(2).map(|w| (w[1] - w[0]).length()).sum()
    }
}

/// The path with extra points so that no two are more than `spacing` apart: a smooth
/// trajectory through them then stays close to the straight segments.
fn densify(path: &[DVec3], spacing: f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(path.len());
    for pair in path.windows(2) {
        let steps = ((pair[1] - pair[0]).length() / spacing).ceil().max(1.0) as usize;
        for k in 0..steps {
            out.push(pair[0] + (pair[1] - pair[0]) * (k as f64 / steps as f64));
        }
    }
    out.extend(path.last().copied());
    out
}

/// The path cut at `length` metres (the paper's flight length).
fn truncate_path(path: &[DVec3], length: f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(path.len());
    let mut travelled = 0.0;
    for (i, &p) in path.iter().enumerate() {
        if i == 0 {
            out.push(p);
            continue;
        }
        let prev = path[i - 1];
        let step = (p - prev).length();
        if travelled + step >= length {
            let f = (length - travelled) / step;
            out.push(prev + (p - prev) * f);
            return out;
        }
        travelled += step;
        out.push(p);
    }
    out
}

mod surfels;

pub use planned_path::{plan_path, PathPlanning};
