//! Replaying a profile: options, the sequence, and the sampling loops with
//! the plugin's safety checks.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::RigError;
use crate::clock::Clock;
use crate::measurement::{FaultRecord, Measurement, SafeStopRecord, Sample, SetpointRecord};
use crate::protocol::objects::DriveState;
use crate::rig::{Limits, Reading, Rig, StopStep};

/// A flag that stops a replay when raised (the CLI raises it on Ctrl-C).
///
/// It is checked at least once per sample period; a raised flag ends the
/// replay with [`RigError::Interrupted`] and a safe stop.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(pub Option<Arc<AtomicBool>>);

impl Interrupt {
    /// An interrupt that follows `flag`.
    pub fn new(flag: Arc<AtomicBool>) -> Self {
        Interrupt(Some(flag))
    }

    /// Whether the flag is raised.
    pub fn raised(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
    }
}

impl PartialEq for Interrupt {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// How to replay: limits, timing and the rest criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayOptions {
    /// The limits enforced throughout.
    pub limits: Limits,
    /// Interval between samples of position, current and state, s (default
    /// `0.02`). Faults are noticed and the safe stop sent within about one
    /// period; over RS232 a sample (three exchanges) takes 5–15 ms.
    pub sample_period: f64,
    /// How late a set point may be acknowledged before the replay aborts, s
    /// (default `0.010`).
    pub late_margin: f64,
    /// Time from enabling to the first set point, s (default `0.05`).
    pub lead_time: f64,
    /// The arm is at rest once its position stays within `rest_tolerance`
    /// for this long, s (default `0.25`).
    pub rest_window: f64,
    /// Position band for the rest test, rad (default `2e-4`, about 3 counts
    /// of a 500-line encoder through 54:1).
    pub rest_tolerance: f64,
    /// Longest run-out after the stroke before giving up, s (default `5.0`).
    pub max_runout: f64,
    /// Largest allowed |actual − set point| current, A, once a set point has
    /// settled; `None` only logs (default `Some(0.15)`).
    pub current_tolerance: Option<f64>,
    /// Time after a set point's acknowledgement before the current is
    /// compared with it, s (default `0.005`).
    pub current_settle: f64,
    /// Stops the replay when raised (not serialised).
    #[serde(skip)]
    pub interrupt: Interrupt,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            limits: Limits::default(),
            sample_period: 0.02,
            late_margin: 0.010,
            lead_time: 0.05,
            rest_window: 0.25,
            rest_tolerance: 2e-4,
            max_runout: 5.0,
            current_tolerance: Some(0.15),
            current_settle: 0.005,
            interrupt: Interrupt::default(),
        }
    }
}

impl ReplayOptions {
    /// Checks every option; the error names the field.
    ///
    /// # Errors
    /// If a value is not finite and positive, or the limits are invalid.
    pub fn validate(&self) -> Result<(), RigError> {
        self.limits.validate()?;
        for (field, v) in [
            ("sample_period", self.sample_period),
            ("late_margin", self.late_margin),
            ("rest_window", self.rest_window),
            ("rest_tolerance", self.rest_tolerance),
            ("max_runout", self.max_runout),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(RigError::Invalid {
                    field,
                    message: format!("{v} must be finite and > 0"),
                });
            }
        }
        for (field, v) in [
            ("lead_time", self.lead_time),
            ("current_settle", self.current_settle),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(RigError::Invalid {
                    field,
                    message: format!("{v} must be finite and ≥ 0"),
                });
            }
        }
        if let Some(t) = self.current_tolerance
            && !(t.is_finite() && t > 0.0)
        {
            return Err(RigError::Invalid {
                field: "current_tolerance",
                message: format!("{t} must be finite and > 0"),
            });
        }
        Ok(())
    }
}

/// Checks a profile against the limits before anything is sent.
///
/// # Errors
/// [`RigError::ProfileRefused`] naming the first segment beyond
/// `limits.max_current` (or not finite); [`RigError::Invalid`] for an empty
/// profile or a bad stroke time.
pub fn check_profile(profile: &[f64], stroke_time: f64, limits: &Limits) -> Result<(), RigError> {
    if profile.is_empty() {
        return Err(RigError::Invalid {
            field: "profile",
            message: "it has no segments".into(),
        });
    }
    if !(stroke_time.is_finite() && stroke_time > 0.0) {
        return Err(RigError::Invalid {
            field: "stroke_time",
            message: format!("{stroke_time} s must be finite and > 0"),
        });
    }
    let max_ma = i32::from(limits.max_milliamps());
    for (step, &current) in profile.iter().enumerate() {
        if !current.is_finite() || (current * 1000.0).round().abs() as i32 > max_ma {
            return Err(RigError::ProfileRefused {
                step,
                current,
                max_current: limits.max_current,
            });
        }
    }
    Ok(())
}

/// Replays `profile` (A per segment over `stroke_time` s) on `rig` and
/// measures the motion through its run-out to rest.
///
/// The sequence: check the profile against `options.limits` (refuse, never
/// clip: a profile beyond `max_current` returns [`RigError::ProfileRefused`]
/// before the port is touched), connect, configure (Current Mode, the
/// drive's current limit), read the start, enable, play with sampling, run
/// out at 0 A until rest, read the final position, disable.
///
/// # Errors
/// Before anything was sent: [`RigError::ProfileRefused`] or
/// [`RigError::Invalid`]. After: [`RigError::Aborted`], holding the cause
/// and the measurement with every sample so far, the fault and the safe stop
/// (0 mA, then disable) that was made at once.
pub fn replay(
    rig: &mut dyn Rig,
    profile: &[f64],
    stroke_time: f64,
    options: &ReplayOptions,
) -> Result<Measurement, RigError> {
    options.validate()?;
    check_profile(profile, stroke_time, &options.limits)?;
    let detect = rig.detection_time();
    if detect > options.sample_period / 2.0 {
        return Err(RigError::Invalid {
            field: "sample_period",
            message: format!(
                "{} s must be at least twice the link's reply timeout {detect} s, so a dead link is noticed and the safe stop sent within one period",
                options.sample_period
            ),
        });
    }
    let mut m = Measurement::new(rig, profile, stroke_time, options);
    match run(rig, profile, stroke_time, options, &mut m) {
        Ok(()) => {
            m.completed = true;
            m.link = rig.link_stats();
            Ok(m)
        }
        Err(cause) => {
            let clock = rig.clock();
            let detected = clock.seconds();
            let mut stop = rig.safe_stop();
            let rel = |t: f64| t - m.epoch;
            stop.started = rel(stop.started);
            stop.finished = rel(stop.finished);
            for s in [&mut stop.zero_current, &mut stop.disable] {
                if let StopStep::Acknowledged { at } = s {
                    *at = rel(*at);
                }
            }
            m.faults.push(FaultRecord {
                t: rel(detected),
                kind: cause.kind().to_string(),
                message: cause.to_string(),
            });
            m.safe_stop = Some(SafeStopRecord {
                detected: rel(detected),
                stop,
            });
            m.link = rig.link_stats();
            Err(RigError::Aborted {
                cause: Box::new(cause),
                measurement: Box::new(m),
            })
        }
    }
}

fn run(
    rig: &mut dyn Rig,
    profile: &[f64],
    stroke_time: f64,
    options: &ReplayOptions,
    m: &mut Measurement,
) -> Result<(), RigError> {
    check_interrupt(options)?;
    m.drive = Some(rig.connect()?);
    rig.configure(&options.limits)?;
    let start = rig.sample()?;
    m.start_counts = Some(start.counts);
    m.start_position = Some(start.position);
    check_interrupt(options)?;
    rig.enable()?;
    rig.play(profile, stroke_time, options, m)?;
    rig.wait_for_rest(options, m)?;
    let (counts, position) = rig.read_position()?;
    m.final_counts = Some(counts - start.counts);
    m.final_position = Some(position - start.position);
    rig.disable()?;
    Ok(())
}

fn check_interrupt(options: &ReplayOptions) -> Result<(), RigError> {
    if options.interrupt.raised() {
        Err(RigError::Interrupted)
    } else {
        Ok(())
    }
}

/// Sleeps until clock time `until` (s), looking at the interrupt flag at
/// least every quarter sample period.
fn sleep_checked(clock: &dyn Clock, until: f64, options: &ReplayOptions) -> Result<(), RigError> {
    let slice = options.sample_period / 4.0;
    loop {
        check_interrupt(options)?;
        let now = clock.seconds();
        if now >= until {
            return Ok(());
        }
        clock.sleep_until(Duration::from_secs_f64(until.min(now + slice).max(0.0)));
    }
}

/// The checks run on every sample.
struct Guard {
    commanded: f64,
    acked: f64,
    deviating: u32,
    max_sample_s: f64,
}

impl Guard {
    fn new(acked: f64) -> Self {
        Guard {
            commanded: 0.0,
            acked,
            deviating: 0,
            max_sample_s: 0.0,
        }
    }

    /// Time to reserve before a set point for a sample, s.
    fn budget(&self, detect: f64) -> f64 {
        if self.max_sample_s > 0.0 {
            1.5 * self.max_sample_s
        } else {
            3.0 * detect
        }
    }

    fn sample<R: Rig + ?Sized>(
        &mut self,
        rig: &mut R,
        options: &ReplayOptions,
        m: &mut Measurement,
    ) -> Result<Sample, RigError> {
        let r: Reading = rig.sample()?;
        self.max_sample_s = self.max_sample_s.max(r.duration);
        let (c0, p0) = (m.start_counts.unwrap_or(0), m.start_position.unwrap_or(0.0));
        let s = Sample {
            t: r.t - m.epoch,
            counts: r.counts - c0,
            position: r.position - p0,
            current: r.current,
            commanded: self.commanded,
            statusword: r.statusword,
            duration: r.duration,
        };
        let previous = m.samples.last().cloned();
        m.samples.push(s.clone());
        match DriveState::from_statusword(r.statusword) {
            DriveState::Fault | DriveState::FaultReactionActive => {
                return Err(RigError::DriveFault {
                    statusword: r.statusword,
                    code: rig.fault_code(),
                });
            }
            DriveState::OperationEnabled => {}
            state => {
                return Err(RigError::DriveDisabled {
                    state,
                    statusword: r.statusword,
                });
            }
        }
        let l = &options.limits;
        if s.position < l.position_min || s.position > l.position_max {
            return Err(RigError::OutsideEnvelope {
                position: s.position,
                min: l.position_min,
                max: l.position_max,
                t: s.t,
            });
        }
        if let Some(p) = previous {
            let dt = s.t - p.t;
            if dt > 1e-3 {
                let speed = (s.position - p.position) / dt;
                if speed.abs() > l.max_speed {
                    return Err(RigError::Overspeed {
                        speed,
                        max_speed: l.max_speed,
                        t: s.t,
                    });
                }
            }
        }
        if let Some(tol) = options.current_tolerance {
            if r.t - self.acked >= options.current_settle
                && (s.current - self.commanded).abs() > tol
            {
                self.deviating += 1;
                // Two in a row: one reading can catch a noise spike.
                if self.deviating >= 2 {
                    return Err(RigError::CurrentDeviation {
                        commanded: self.commanded,
                        actual: s.current,
                        tolerance: tol,
                        t: s.t,
                    });
                }
            } else {
                self.deviating = 0;
            }
        }
        Ok(s)
    }
}

/// The default [`Rig::play`]: set points by the rig's clock, samples between them.
pub(crate) fn play_profile<R: Rig + ?Sized>(
    rig: &mut R,
    profile: &[f64],
    stroke_time: f64,
    options: &ReplayOptions,
    m: &mut Measurement,
) -> Result<(), RigError> {
    check_profile(profile, stroke_time, &options.limits)?;
    let clock = rig.clock();
    let detect = rig.detection_time();
    let t0 = clock.seconds() + options.lead_time;
    m.epoch = t0;
    let n = profile.len();
    let period = options.sample_period;
    let mut guard = Guard::new(t0);
    let mut next_sample = t0;
    let margin = options.late_margin;
    for (k, amps) in profile.iter().copied().chain([0.0]).enumerate() {
        let tk = t0 + stroke_time * k as f64 / n as f64;
        // Sample while there is room before the set point.
        while next_sample + guard.budget(detect) <= tk {
            sleep_checked(clock.as_ref(), next_sample, options)?;
            guard.sample(rig, options, m)?;
            next_sample += period;
            while next_sample < clock.seconds() {
                next_sample += period;
                m.skipped_samples += 1;
            }
        }
        sleep_checked(clock.as_ref(), tk, options)?;
        let late = clock.seconds() - tk;
        if late > margin {
            return Err(RigError::LateSetpoint {
                step: k,
                late_ms: late * 1e3,
                margin_ms: margin * 1e3,
                sent: false,
            });
        }
        let ex = rig.set_current(amps)?;
        m.setpoints.push(SetpointRecord {
            step: k,
            commanded: amps,
            milliamps: ex.milliamps,
            scheduled: tk - t0,
            sent: ex.sent - t0,
            acked: ex.acked - t0,
            late_by: ex.acked - tk,
        });
        guard.commanded = amps;
        guard.acked = ex.acked;
        if ex.acked - tk > margin {
            return Err(RigError::LateSetpoint {
                step: k,
                late_ms: (ex.acked - tk) * 1e3,
                margin_ms: margin * 1e3,
                sent: true,
            });
        }
        if k < n && next_sample < tk {
            next_sample = tk;
        }
    }
    Ok(())
}

/// The default [`Rig::wait_for_rest`]: sample at 0 A until the position holds still.
pub(crate) fn sample_until_rest<R: Rig + ?Sized>(
    rig: &mut R,
    options: &ReplayOptions,
    m: &mut Measurement,
) -> Result<(), RigError> {
    let clock = rig.clock();
    let end = m.epoch + m.stroke_time;
    let deadline = end + options.max_runout;
    let acked = m.setpoints.last().map_or(end, |p| p.acked + m.epoch);
    let mut guard = Guard::new(acked);
    let mut still: Option<Sample> = None;
    let mut next = clock.seconds();
    loop {
        sleep_checked(clock.as_ref(), next, options)?;
        let s = guard.sample(rig, options, m)?;
        match &still {
            Some(first) if (s.position - first.position).abs() <= options.rest_tolerance => {
                if s.t - first.t >= options.rest_window {
                    m.rest_time = Some(first.t);
                    return Ok(());
                }
            }
            _ => still = Some(s.clone()),
        }
        if s.t + m.epoch > deadline {
            return Err(RigError::NoRest {
                max_runout: options.max_runout,
            });
        }
        next += options.sample_period;
        while next < clock.seconds() {
            next += options.sample_period;
            m.skipped_samples += 1;
        }
    }
}
