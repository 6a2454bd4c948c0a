//! Reading a recording back for identification (`rpp_tune identify --bag`): the
//! `joint_states` and `joint_commands` of a rosbag2 MCAP bag (a bag directory as
//! `rpp_record` or `ros2 bag record` writes it, or one `.mcap` file), decoded from CDR, each
//! command paired with the state it answers (its header stamp is that state's stamp), cut
//! into contiguous segments at missing samples, in model joint order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use nalgebra::Vector3;

use crate::ident::identify::Segment;
use crate::ros::msgs::{decode_cdr, JointState};

/// The two topics, as the nodes publish them.
pub const STATES_TOPIC: &str = "/joint_states";
pub const COMMANDS_TOPIC: &str = "/joint_commands";

/// Stamped messages of one topic (header stamp in ns), in stamp order.
pub type Stamped = Vec<(i64, JointState)>;

/// What [`read`] found.
#[derive(Debug)]
pub struct JointRecording {
    pub states: Stamped,
    pub commands: Stamped,
    /// Messages that did not decode, per topic.
    pub undecodable: usize,
}

fn files(bag: &Path) -> Result<Vec<PathBuf>> {
    if bag.is_dir() {
        let f = crate::record::reindex::bag_files(bag)?;
        if f.is_empty() {
            bail!("{}: a directory with no .mcap file", bag.display());
        }
        Ok(f)
    } else if bag.exists() {
        Ok(vec![bag.to_path_buf()])
    } else {
        bail!(
            "{}: no such bag (give the bag directory or one .mcap file)",
            bag.display()
        )
    }
}

/// Read both topics from every file of the bag.
pub fn read(bag: &Path) -> Result<JointRecording> {
    let mut rec = JointRecording {
        states: vec![],
        commands: vec![],
        undecodable: 0,
    };
    let mut seen: Vec<String> = vec![];
    for f in files(bag)? {
        let bytes = std::fs::read(&f).with_context(|| format!("cannot read {}", f.display()))?;
        let stream = mcap::MessageStream::new(&bytes).with_context(|| format!("{}: not an MCAP file", f.display()))?;
        for m in stream {
            let m = m.with_context(|| format!("{}: a damaged record (try rpp_record --reindex)", f.display()))?;
            let topic = m.channel.topic.as_str();
            let into = match topic {
                STATES_TOPIC => &mut rec.states,
                COMMANDS_TOPIC => &mut rec.commands,
                other => {
                    if !seen.iter().any(|s| s == other) {
                        seen.push(other.to_string());
                    }
                    continue;
                }
            };
            match decode_cdr::<JointState>(&m.data) {
                Ok(js) => {
                    let st = &js.header.stamp;
                    into.push((st.sec as i64 * 1_000_000_000 + st.nanosec as i64, js));
                }
                Err(_) => rec.undecodable += 1,
            }
        }
    }
    for (v, t) in [(&rec.states, STATES_TOPIC), (&rec.commands, COMMANDS_TOPIC)] {
        if v.is_empty() {
            bail!(
                "{}: no `{t}` messages (topics in the bag: {}); record both {STATES_TOPIC} and {COMMANDS_TOPIC} (rpp_record does by default)",
                bag.display(),
                if seen.is_empty() { "none".to_string() } else { seen.join(", ") }
            );
        }
    }
    rec.states.sort_by_key(|(t, _)| *t);
    rec.commands.sort_by_key(|(t, _)| *t);
    Ok(rec)
}

fn pick(msg: &JointState, field: &[f64], joints: &[String; 3], what: &str) -> Result<Vector3<f64>, String> {
    let mut v = Vector3::zeros();
    for (i, j) in joints.iter().enumerate() {
        let k = msg
            .name
            .iter()
            .position(|n| n == j)
            .ok_or_else(|| format!("joint `{j}` missing from a {what}"))?;
        v[i] = *field.get(k).ok_or_else(|| format!("a {what} has no value for `{j}`"))?;
    }
    Ok(v)
}

/// The pairs (state k, the command answering it: its stamp is state k's) as segments of
/// consecutive plant steps. Each state is one plant step of 1/rate: under `use_sim_time` the
/// stamps are plant time and a gap over 1.5 periods (a lost state) starts a new segment; on
/// the wall clock the stamps jitter (and a stalled sim skips wall time, not plant time), so
/// the states are taken as consecutive. A state without its command (the controller answered
/// a newer one, or the command was lost) gets the previous command, which is what the plant
/// held. Returns the segments, the rate (Hz, from the median stamp step) and the number of
/// states without their own command.
pub fn segments(rec: &JointRecording, joints: &[String; 3]) -> Result<(Vec<Segment>, f64, usize)> {
    let commands: HashMap<i64, &JointState> = rec.commands.iter().map(|(t, m)| (*t, m)).collect();
    let mut steps: Vec<i64> = rec
        .states
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .filter(|d| *d > 0)
        .collect();
    if steps.is_empty() {
        bail!("fewer than two joint states with distinct stamps");
    }
    steps.sort_unstable();
    let period = steps[steps.len() / 2];
    let exact = steps.iter().filter(|d| (**d - period).abs() <= 1_000).count();
    let plant_time = exact as f64 >= 0.99 * steps.len() as f64;
    let mut out = vec![];
    let mut cur = Segment::default();
    let mut unanswered = 0;
    let mut last: Option<i64> = None;
    let mut held: Option<&JointState> = None;
    for (t, s) in &rec.states {
        if last == Some(*t) {
            continue; // a repeated state (lockstep resends an unanswered one)
        }
        if plant_time && last.is_some_and(|l| (*t - l) as f64 > 1.5 * period as f64) && !cur.q.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        last = Some(*t);
        let c = match commands.get(t) {
            Some(c) => *c,
            None => {
                unanswered += 1;
                match held {
                    Some(c) => c,
                    None => continue, // nothing commanded yet
                }
            }
        };
        held = Some(c);
        let q = pick(s, &s.position, joints, "joint_states position").map_err(anyhow::Error::msg)?;
        let qd = pick(s, &s.velocity, joints, "joint_states velocity").map_err(anyhow::Error::msg)?;
        let tau = pick(c, &c.effort, joints, "joint_commands effort").map_err(anyhow::Error::msg)?;
        cur.q.push(q);
        cur.qd.push(qd);
        cur.tau.push(tau);
    }
    if !cur.q.is_empty() {
        out.push(cur);
    }
    Ok((out, 1e9 / period as f64, unanswered))
}
