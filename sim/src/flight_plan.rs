//! What to fly: a generated scene and its path, a scene's path at a logged flight's speed,
//! or a real map with a TUM trajectory. Shared by every command and service that flies.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::DVec3;

use crate::import::{read_map, voxel_downsample, ImportError};
use crate::motion::{
    follow_speed_profile, human_like, read_tum, PilotStyle, Trajectory, TrajectoryError, TumError,
};
use crate::scene::{plan_path, PathPlanning, Scene, SceneError};

/// Flights start at this sensor time, so that no time is near zero.
pub const START_NS: u64 = 1_000_000_000_000;

/// The scene flown when none is named.
pub const DEFAULT_SCENE: &str = "road-tunnel";

/// Where to fly. `map` flies a real map, along `trajectory` or along a path planned through
/// its free space; otherwise the generated `scene`
/// (default road-tunnel), along its path or with the speed over time of `motion`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlightPlan {
    pub scene: Option<String>,
    pub map: Option<PathBuf>,
    pub trajectory: Option<PathBuf>,
    pub motion: Option<PathBuf>,
    /// The scene's seed (its geometry, and the pilot's choices of a human-like flight).
    pub seed: u64,
    /// Fly a generated scene's path as a pilot would ([`human_like`]) instead of cruising
    /// at one speed with the nose on the path.
    pub human_like: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum FlightPlanError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("cannot plan a flight through {scene}: {source}")]
    Path {
        scene: String,
        #[source]
        source: TrajectoryError,
    },
    #[error("cannot fly the trajectory {path}: {source}")]
    Trajectory {
        path: PathBuf,
        #[source]
        source: TrajectoryError,
    },
    #[error("cannot fly {scene} with the motion of {path}: {source}")]
    Motion {
        scene: String,
        path: PathBuf,
        #[source]
        source: TrajectoryError,
    },
    #[error(transparent)]
    Tum(#[from] TumError),
    #[error(transparent)]
    Map(#[from] ImportError),
    #[error("cannot fly the path planned through {map}: {source}")]
    PlannedPath {
        map: PathBuf,
        #[source]
        source: TrajectoryError,
    },
}

impl FlightPlan {
    /// The scene's name as reports show it (the map's path for a real map).
    pub fn scene_name(&self) -> String {
        match (&self.scene, &self.map) {
            (_, Some(map)) => map.display().to_string(),
            (Some(name), None) => name.clone(),
            (None, None) => DEFAULT_SCENE.to_string(),
        }
    }

    /// The scene and the trajectory to fly.
    pub fn load(&self) -> Result<(Arc<Scene>, Trajectory), FlightPlanError> {
        match (&self.scene, &self.map, &self.trajectory) {
            (_, Some(map), Some(trajectory)) => load_map_flight(map, trajectory),
            (_, Some(map), None) => load_planned_flight(map, self.seed, self.human_like),
            (name, None, _) => {
                let name = name.as_deref().unwrap_or(DEFAULT_SCENE);
                let scene = Scene::by_name(name, self.seed)?;
                let trajectory = match &self.motion {
                    None if self.human_like => human_like(
                        &scene.path,
                        scene.speed,
                        &PilotStyle::default(),
                        self.seed,
                        START_NS,
                    )
                    .map_err(|source| FlightPlanError::Path {
                        scene: name.to_string(),
                        source,
                    })?,
                    None => Trajectory::along_path(&scene.path, scene.speed, 1.0, START_NS)
                        .map_err(|source| FlightPlanError::Path {
                            scene: name.to_string(),
                            source,
                        })?,
                    Some(log) => {
                        let logged = Trajectory::from_tum(&read_tum(log)?).map_err(|source| {
                            FlightPlanError::Trajectory {
                                path: log.clone(),
                                source,
                            }
                        })?;
                        follow_speed_profile(&logged, &scene.path, START_NS, 0.5).map_err(
                            |source| FlightPlanError::Motion {
                                scene: name.to_string(),
                                path: log.clone(),
                                source,
                            },
                        )?
                    }
                };
                Ok((Arc::new(scene), trajectory))
            }
        }
    }
}

/// Mean speed through a real map without a trajectory: 2.2 m/s, the median of the paper's
/// scenes' speeds.
pub const REAL_MAP_SPEED: f64 = 2.2;

/// A real map with a path planned through its free space ([`plan_path`]), flown human-like
/// or at [`REAL_MAP_SPEED`].
fn load_planned_flight(
    map: &Path,
    seed: u64,
    human_like: bool,
) -> Result<(Arc<Scene>, Trajectory), FlightPlanError> {
    let mut map_points = read_map(map)?;
    map_points.points = voxel_downsample(&map_points.points, 0.1);
    let name = map
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let path = plan_path(&name, &map_points.points, &PathPlanning::default())?;
    let trajectory = if human_like {
        crate::motion::human_like(
            &path,
            REAL_MAP_SPEED,
            &PilotStyle::default(),
            seed,
            START_NS,
        )
    } else {
        Trajectory::along_path(&path, REAL_MAP_SPEED, 1.0, START_NS)
    }
    .map_err(|source| FlightPlanError::PlannedPath {
        map: map.to_path_buf(),
        source,
    })?;
    let scene = Scene::from_point_map(&name, &map_points, path, REAL_MAP_SPEED)?;
    Ok((Arc::new(scene), trajectory))
}

fn load_map_flight(
    map: &Path,
    trajectory: &Path,
) -> Result<(Arc<Scene>, Trajectory), FlightPlanError> {
    let points = read_map(map)?;
    let samples = read_tum(trajectory)?;
    let flight = Trajectory::from_tum(&samples).map_err(|source| FlightPlanError::Trajectory {
        path: trajectory.to_path_buf(),
        source,
    })?;
    let mut map_points = points;
    map_points.points = voxel_downsample(&map_points.points, 0.1);
    let path: Vec<DVec3> = samples.iter().map(|s| s.position).collect();
    let seconds = (flight.end_ns() - flight.start_ns()) as f64 * 1e-9;
    let speed = (flight.length_m() / seconds.max(1e-3)).max(0.1);
    let name = map
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let scene = Scene::from_point_map(&name, &map_points, path, speed)?;
    Ok((Arc::new(scene), flight))
}
