//! A CartPole served by the generic lookout worker: the template for serving your own Rust
//! environment. Implement [`EnvServer`] (which presets exist, how a session's envs are built)
//! and [`ServedEnvs`] (reset, step, outputs), then call `lookout_worker::serve` (see
//! `main.rs`); the Python learner trains it with `ZenohVecEnv(preset="cartpole")`.
//!
//! The dynamics are the classic cart-pole of Barto, Sutton and Anderson (1983) as gymnasium's
//! `CartPole-v1` integrates them (Euler, 0.02 s), with a continuous force: action
//! `a in [-1, 1]` pushes the cart with `a x` [`FORCE_N`]. Reward 1 per step; the episode
//! terminates when the pole leans more than 12 degrees or the cart leaves +-2.4 m, and is
//! truncated after [`EPISODE_STEPS`] steps.
//!
//! lookout's protocol carries observations normalised to [0, 1] (the learner's observation
//! space is `Box(0, 1)`), so each state variable is mapped linearly from its range
//! ([`OBS_RANGES`]) and clipped. Env `i` of run `seed` starts episode `e` from a state drawn
//! from its own stream keyed by (`seed`, `i`, `e`), so episodes do not depend on the worker.
//!
//! Each episode reports two metrics ([`METRICS`]: the mean absolute pole angle and cart
//! offset), and the server plays two scripted policies ([`SCRIPTED_POLICIES`]: `balance`, a
//! linear state feedback that keeps the pole up, and `still`, no force) on evaluation games,
//! what `lookout eval --env cartpole --baseline balance` compares a learned policy with.

use std::sync::atomic::{AtomicBool, Ordering};

use lookout_env_api::rayon::ThreadPool;
use lookout_env_api::{serde_json, EnvError, EnvServer, ResetStart, ServedEnvs, StepOutputs, StepThreads};
use lookout_proto::{
    Better, EnvSpec, EpisodeEnd, ErrorCode, EvaluateReply, EvaluateRequest, GameResult, MetricSpec, ObsPart,
    OpenRequest, Spaces,
};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The one preset this server opens.
pub const PRESET: &str = "cartpole";
/// Its one profile (a request naming none gets it too).
pub const PROFILE: &str = "default";
/// Control period, seconds.
pub const DT_S: f64 = 0.02;
/// Steps after which an episode is truncated.
pub const EPISODE_STEPS: u32 = 500;
/// Force of a full action, newtons.
pub const FORCE_N: f64 = 10.0;
/// The range of each state variable that maps to [0, 1]: cart position m, cart velocity m/s,
/// pole angle rad, pole angular velocity rad/s.
pub const OBS_RANGES: [(f64, f64); 4] = [(-4.8, 4.8), (-5.0, 5.0), (-0.42, 0.42), (-5.0, 5.0)];

const GRAVITY_M_S2: f64 = 9.8;
const CART_MASS_KG: f64 = 1.0;
const POLE_MASS_KG: f64 = 0.1;
const POLE_HALF_LENGTH_M: f64 = 0.5;
const MAX_ANGLE_RAD: f64 = 12.0 * std::f64::consts::PI / 180.0;
const MAX_POSITION_M: f64 = 2.4;
const OBS_DIM: usize = 4;

/// The metrics of every episode, in wire order: (name, label, unit); smaller is better for
/// both, and the pole angle is the headline.
pub const METRICS: [(&str, &str, &str); 2] = [
    ("mean_abs_pole_angle_rad", "pole angle", "rad"),
    ("mean_abs_cart_position_m", "cart offset", "m"),
];

/// The scripted policies [`CartPoleServer`] evaluates: `balance` pushes with
/// [`BALANCE_GAINS`] `. state` (clipped), `still` never pushes.
pub const SCRIPTED_POLICIES: [&str; 2] = ["balance", "still"];

/// The gains of the `balance` policy on (cart position, cart velocity, pole angle, angular
/// velocity), action per unit.
pub const BALANCE_GAINS: [f64; 4] = [0.1, 0.3, 8.0, 1.2];

/// Opens CartPole sessions.
#[derive(Debug, Clone, Copy, Default)]
pub struct CartPoleServer;

impl EnvServer for CartPoleServer {
    fn presets(&self) -> Vec<String> {
        vec![PRESET.to_owned()]
    }

    fn profiles(&self) -> Vec<String> {
        vec![PROFILE.to_owned()]
    }

    fn default_profile(&self) -> String {
        PROFILE.to_owned()
    }

    fn scripted_policies(&self) -> Vec<String> {
        SCRIPTED_POLICIES.iter().map(|&p| p.to_owned()).collect()
    }

    fn open(&self, request: &OpenRequest, _threads: &StepThreads) -> Result<Box<dyn ServedEnvs>, EnvError> {
        check_configuration(&request.preset, &request.config_overrides, &request.profile)?;
        Ok(Box::new(CartPoleEnvs::new(request)))
    }

    fn evaluate(
        &self,
        request: &EvaluateRequest,
        _pool: &ThreadPool,
        cancel: &AtomicBool,
    ) -> Result<EvaluateReply, EnvError> {
        let preset = if request.preset.is_empty() {
            PRESET
        } else {
            &request.preset
        };
        check_configuration(preset, &request.config_overrides, &request.profile)?;
        let policy: fn(&State) -> f64 = match request.policy.as_str() {
            "balance" => |s| BALANCE_GAINS.iter().zip(s).map(|(k, x)| k * x).sum(),
            "still" => |_| 0.0,
            other => {
                return Err(EnvError::new(
                    ErrorCode::BadRequest,
                    format!(
                        "unknown scripted policy `{other}`; cartpole plays {}",
                        SCRIPTED_POLICIES.join(", ")
                    ),
                ))
            }
        };
        let mut games = Vec::with_capacity(request.games.len());
        for &game in &request.games {
            if cancel.load(Ordering::Relaxed) {
                return Err(EnvError::new(
                    ErrorCode::Internal,
                    "evaluation cancelled: its learner is gone",
                ));
            }
            games.push(play_game(request.run_seed, game, policy));
        }
        Ok(EvaluateReply {
            preset: PRESET.to_owned(),
            profile: PROFILE.to_owned(),
            coverage_cells_per_m: 0,
            coverage_rows: 0,
            coverage_cols: 0,
            metrics: metric_specs(),
            games,
        })
    }

    fn name(&self) -> String {
        PRESET.to_owned()
    }
}

/// The preset, overrides and profile of a request: `cartpole`, none and `default` (or none).
fn check_configuration(preset: &str, overrides: &str, profile: &str) -> Result<(), EnvError> {
    if preset != PRESET {
        return Err(EnvError::new(
            ErrorCode::UnknownPreset,
            format!("unknown preset `{preset}`; this worker serves `{PRESET}`"),
        ));
    }
    if !overrides.trim().is_empty() || !matches!(profile, "" | PROFILE) {
        return Err(EnvError::new(
            ErrorCode::InvalidConfig,
            "invalid configuration: cartpole takes no overrides and only the `default` profile",
        ));
    }
    Ok(())
}

/// The wire descriptions of [`METRICS`].
fn metric_specs() -> Vec<MetricSpec> {
    METRICS
        .iter()
        .enumerate()
        .map(|(i, &(name, label, unit))| MetricSpec {
            name: name.to_owned(),
            label: label.to_owned(),
            unit: unit.to_owned(),
            better: Better::Lower,
            headline: i == 0,
        })
        .collect()
}

/// Game `game` of run `seed` (episode 0 of env index `game`) played to its end by `policy`
/// (action from state, clipped to [-1, 1]).
fn play_game(seed: u64, game: u64, policy: fn(&State) -> f64) -> GameResult {
    let mut episode = Episode::start(initial_state(seed, game, 0));
    loop {
        let action = policy(&episode.state).clamp(-1.0, 1.0);
        if episode.step(action) != Ending::Running {
            break;
        }
    }
    GameResult {
        game,
        episode_return: episode.episode_return,
        length: episode.steps,
        metrics: episode.metric_values().to_vec(),
        field_coverage: 0.0,
        coverage_counts: Vec::new(),
    }
}

/// Cart position m, cart velocity m/s, pole angle rad (0 upright), angular velocity rad/s.
type State = [f64; 4];

/// How a step left an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ending {
    Running,
    Terminated,
    Truncated,
}

/// One episode in progress: its state and what it has accumulated.
#[derive(Debug, Clone, Copy)]
struct Episode {
    state: State,
    steps: u32,
    episode_return: f64,
    /// Sums over steps of |pole angle| rad and |cart position| m.
    sum_abs_angle_rad: f64,
    sum_abs_position_m: f64,
}

impl Episode {
    fn start(state: State) -> Episode {
        Episode {
            state,
            steps: 0,
            episode_return: 0.0,
            sum_abs_angle_rad: 0.0,
            sum_abs_position_m: 0.0,
        }
    }

    /// One step with `action` in [-1, 1]: reward 1, then whether the episode ended.
    fn step(&mut self, action: f64) -> Ending {
        self.state = dynamics(self.state, FORCE_N * action);
        self.steps += 1;
        self.episode_return += 1.0;
        self.sum_abs_angle_rad += self.state[2].abs();
        self.sum_abs_position_m += self.state[0].abs();
        if fallen(&self.state) {
            Ending::Terminated
        } else if self.steps >= EPISODE_STEPS {
            Ending::Truncated
        } else {
            Ending::Running
        }
    }

    /// The values of [`METRICS`] so far (0 before the first step).
    fn metric_values(&self) -> [f64; 2] {
        let steps = f64::from(self.steps.max(1));
        [self.sum_abs_angle_rad / steps, self.sum_abs_position_m / steps]
    }
}

/// One Euler step of the dynamics under `force_n`.
fn dynamics(s: State, force_n: f64) -> State {
    let [x, x_dot, theta, theta_dot] = s;
    let (sin, cos) = theta.sin_cos();
    let total_mass = CART_MASS_KG + POLE_MASS_KG;
    let pole_moment = POLE_MASS_KG * POLE_HALF_LENGTH_M;
    let temp = (force_n + pole_moment * theta_dot * theta_dot * sin) / total_mass;
    let theta_acc = (GRAVITY_M_S2 * sin - cos * temp)
        / (POLE_HALF_LENGTH_M * (4.0 / 3.0 - POLE_MASS_KG * cos * cos / total_mass));
    let x_acc = temp - pole_moment * theta_acc * cos / total_mass;
    [
        x + DT_S * x_dot,
        x_dot + DT_S * x_acc,
        theta + DT_S * theta_dot,
        theta_dot + DT_S * theta_acc,
    ]
}

fn fallen(s: &State) -> bool {
    s[0].abs() > MAX_POSITION_M || s[2].abs() > MAX_ANGLE_RAD
}

fn normalise(s: &State, out: &mut [f32]) {
    for ((value, (low, high)), out) in s.iter().zip(OBS_RANGES).zip(out) {
        *out = ((value - low) / (high - low)).clamp(0.0, 1.0) as f32;
    }
}

/// The first state of episode `episode` of env `index` in run `seed`.
fn initial_state(seed: u64, index: u64, episode: u64) -> State {
    let key = seed
        ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ episode.wrapping_mul(0xC2B2_AE3D_27D4_EB4F).rotate_left(17);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(key);
    std::array::from_fn(|_| rng.random_range(-0.05..0.05))
}

/// One session's CartPoles.
struct CartPoleEnvs {
    spec: EnvSpec,
    seed: u64,
    indices: Vec<u64>,
    /// The episode index each env plays.
    episodes: Vec<u64>,
    running: Vec<Episode>,
    obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    terminal_obs: Vec<f32>,
    finished: Vec<EpisodeEnd>,
    finished_metrics: Vec<f64>,
}

impl CartPoleEnvs {
    fn new(request: &OpenRequest) -> CartPoleEnvs {
        let n = request.env_indices.len();
        CartPoleEnvs {
            spec: spec(),
            seed: request.run_seed,
            indices: request.env_indices.iter().map(|&i| u64::from(i)).collect(),
            episodes: vec![0; n],
            running: vec![Episode::start([0.0; 4]); n],
            obs: vec![0.0; n * OBS_DIM],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            terminal_obs: Vec::new(),
            finished: Vec::new(),
            finished_metrics: Vec::new(),
        }
    }

    /// Env `slot` starts its episode `episode`.
    fn start(&mut self, slot: usize, episode: u64) {
        self.episodes[slot] = episode;
        self.running[slot] = Episode::start(initial_state(self.seed, self.indices[slot], episode));
        normalise(
            &self.running[slot].state,
            &mut self.obs[slot * OBS_DIM..(slot + 1) * OBS_DIM],
        );
    }
}

fn spec() -> EnvSpec {
    let part = |name: &str| ObsPart {
        name: name.to_owned(),
        dims: 2,
    };
    EnvSpec {
        preset: PRESET.to_owned(),
        profile: PROFILE.to_owned(),
        spaces: Spaces {
            obs_dim: OBS_DIM as u32,
            obs_parts: vec![part("cart_position_velocity"), part("pole_angle_velocity")],
            map_shape: None,
            action_dim: 1,
            action_low: -1.0,
            action_high: 1.0,
        },
        episode_steps: EPISODE_STEPS,
        dt_s: DT_S,
        metrics: metric_specs(),
        config_toml: format!("episode_steps = {EPISODE_STEPS}\nforce_n = {FORCE_N:?}\ndt_s = {DT_S:?}\n"),
    }
}

impl ServedEnvs for CartPoleEnvs {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn num_envs(&self) -> usize {
        self.running.len()
    }

    fn reset(&mut self, start: ResetStart<'_>) -> Result<(), EnvError> {
        if let ResetStart::Reseed(seed) = start {
            self.seed = seed;
        }
        for slot in 0..self.num_envs() {
            let episode = match start {
                ResetStart::Reseed(_) => 0,
                ResetStart::Episodes(first) => first[slot],
                ResetStart::Next => self.episodes[slot] + 1,
            };
            self.start(slot, episode);
        }
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.terminal_obs.clear();
        self.finished.clear();
        self.finished_metrics.clear();
        Ok(())
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        self.terminal_obs.clear();
        self.finished.clear();
        self.finished_metrics.clear();
        for slot in 0..self.num_envs() {
            let episode = &mut self.running[slot];
            let ending = episode.step(f64::from(actions[slot].clamp(-1.0, 1.0)));
            self.rewards[slot] = 1.0;
            let row = slot * OBS_DIM..(slot + 1) * OBS_DIM;
            normalise(&episode.state, &mut self.obs[row.clone()]);
            self.terminated[slot] = ending == Ending::Terminated;
            self.truncated[slot] = ending == Ending::Truncated;
            if ending != Ending::Running {
                self.terminal_obs.extend_from_slice(&self.obs[row]);
                self.finished.push(EpisodeEnd {
                    slot: slot as u32,
                    length: episode.steps,
                    episode_return: episode.episode_return,
                    worker_lost: false,
                });
                self.finished_metrics.extend(episode.metric_values());
                self.start(slot, self.episodes[slot] + 1);
            }
        }
        Ok(())
    }

    fn outputs(&self) -> StepOutputs<'_> {
        StepOutputs {
            obs: &self.obs,
            maps: &[],
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            terminal_obs: &self.terminal_obs,
            terminal_maps: &[],
        }
    }

    fn finished_episodes(&self, ends: &mut Vec<EpisodeEnd>, metrics: &mut Vec<f64>) {
        ends.extend_from_slice(&self.finished);
        metrics.extend_from_slice(&self.finished_metrics);
    }

    fn attribute_names(&self) -> &'static [&'static str] {
        &["episode_index"]
    }

    fn attribute(&self, name: &str, slot: usize) -> Option<serde_json::Value> {
        (name == "episode_index").then(|| self.episodes[slot].into())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    fn open(envs: u32, seed: u64) -> Box<dyn ServedEnvs> {
        let request = OpenRequest {
            learner_id: "l".into(),
            session_id: 1,
            preset: PRESET.into(),
            config_overrides: String::new(),
            profile: String::new(),
            run_seed: seed,
            env_indices: (0..envs).collect(),
            first_episodes: vec![],
            learner_share: lookout_proto::KeyShare([1; 32]),
        };
        let threads = StepThreads {
            pool: Arc::new(rayon_pool()),
            parallel_min_envs: 0,
        };
        CartPoleServer.open(&request, &threads).unwrap()
    }

    fn rayon_pool() -> lookout_env_api::rayon::ThreadPool {
        lookout_env_api::rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
    }

    #[test]
    fn an_unpushed_pole_falls_and_the_env_resets_itself() {
        let mut envs = open(1, 3);
        envs.reset(ResetStart::Next).unwrap();
        let (mut ends, mut metrics) = (Vec::new(), Vec::new());
        for _ in 0..EPISODE_STEPS {
            envs.step(&[0.0]).unwrap();
            envs.finished_episodes(&mut ends, &mut metrics);
            if !ends.is_empty() {
                break;
            }
        }
        assert_eq!(ends.len(), 1, "a pole left alone falls within an episode");
        assert!(envs.outputs().terminated[0] && ends[0].length < EPISODE_STEPS);
        assert_eq!(ends[0].episode_return, f64::from(ends[0].length));
        assert_eq!(metrics.len(), envs.spec().metrics.len());
        assert!(metrics[0] > 0.0 && metrics[0] < MAX_ANGLE_RAD, "{metrics:?}");
        assert_eq!(
            envs.attribute("episode_index", 0),
            Some(2.into()),
            "reset at 1, then the next"
        );
    }

    #[test]
    fn episodes_depend_on_seed_index_and_episode_only() {
        let mut a = open(3, 7);
        let mut b = open(3, 7);
        a.reset(ResetStart::Episodes(&[0, 5, 9])).unwrap();
        b.reset(ResetStart::Episodes(&[0, 5, 9])).unwrap();
        assert_eq!(a.outputs().obs, b.outputs().obs);
        let first = a.outputs().obs.to_vec();
        assert_ne!(first[..4], first[4..8], "envs differ");
        a.reset(ResetStart::Reseed(8)).unwrap();
        assert_ne!(a.outputs().obs, &first[..]);
        assert!(a.outputs().obs.iter().all(|x| (0.0..=1.0).contains(x)));
    }

    fn evaluate(policy: &str, games: Vec<u64>) -> Result<EvaluateReply, EnvError> {
        let request = EvaluateRequest {
            learner_id: "l".into(),
            session_id: 1,
            preset: PRESET.into(),
            config_overrides: String::new(),
            profile: String::new(),
            run_seed: 5,
            games,
            policy: policy.into(),
        };
        CartPoleServer.evaluate(&request, &rayon_pool(), &AtomicBool::new(false))
    }

    #[test]
    fn the_balance_policy_keeps_the_pole_up_and_standing_still_drops_it() {
        let balance = evaluate("balance", vec![0, 1, 2]).unwrap();
        let still = evaluate("still", vec![0, 1, 2]).unwrap();
        assert_eq!(balance.metrics, metric_specs());
        assert_eq!(lookout_proto::MetricSpec::check_all(&balance.metrics), Ok(()));
        for (b, s) in balance.games.iter().zip(&still.games) {
            assert_eq!(b.length, EPISODE_STEPS, "balanced to the time limit");
            assert!(s.length < EPISODE_STEPS / 4, "fell: {}", s.length);
            assert!(b.metrics[0] < s.metrics[0], "{:?} vs {:?}", b.metrics, s.metrics);
        }
        assert_eq!(
            evaluate("balance", vec![1]).unwrap().games[0],
            balance.games[1],
            "game 1 is game 1"
        );
    }

    #[test]
    fn an_unknown_scripted_policy_is_named_with_the_offered_ones() {
        let err = evaluate("entropy", vec![0]).unwrap_err();
        assert_eq!(err.code, ErrorCode::BadRequest);
        assert!(
            err.message.contains("`entropy`") && err.message.contains("balance, still"),
            "{err}"
        );
        assert_eq!(CartPoleServer.scripted_policies(), SCRIPTED_POLICIES);
    }

    #[test]
    fn only_the_cartpole_preset_opens() {
        let request = OpenRequest {
            learner_id: "l".into(),
            session_id: 1,
            preset: "pattern_base".into(),
            config_overrides: String::new(),
            profile: String::new(),
            run_seed: 0,
            env_indices: vec![0],
            first_episodes: vec![],
            learner_share: lookout_proto::KeyShare([1; 32]),
        };
        let threads = StepThreads {
            pool: Arc::new(rayon_pool()),
            parallel_min_envs: 0,
        };
        let err = CartPoleServer.open(&request, &threads).err().unwrap();
        assert_eq!(err.code, ErrorCode::UnknownPreset);
        assert!(err.message.contains("cartpole"), "{err}");
    }
}
