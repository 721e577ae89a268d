//! Replaying a profile: the sequence and the sampling loops with the
//! plugin's safety checks, as free functions around a [`Rig`].
//!
//! This is the only module that calls a [`Rig`]'s methods (besides the
//! drivers themselves and tests): connect, configure, enable, play with
//! sampling, run out to rest, read the final position, disable, and the safe
//! stop on any error. Keeping the loop here rather than in default methods
//! of the trait means no driver can override a safety rule.

use crate::RigError;
use crate::clock::Clock;
use crate::drive::{Limits, Reading, StopStep};
use crate::measurement::{
    FaultRecord, MEASUREMENT_FORMAT, Measurement, SafeStopRecord, Sample, SetpointRecord,
};
// `crate::replay::ReplayOptions` is the path `grid` imports it by.
pub(crate) use crate::options::ReplayOptions;
use crate::protocol::objects::DriveState;
use crate::rig::Rig;

// Defined here rather than with `ReplayOptions` in `options.rs` because it
// returns a `RigError`, which sits above the records that store the options.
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

// Defined here rather than with the records in `measurement.rs` because it
// asks the rig for its description and clock: only this module calls a `Rig`.
impl Measurement {
    /// An empty measurement for this replay.
    pub fn new(rig: &dyn Rig, profile: &[f64], stroke_time: f64, options: &ReplayOptions) -> Self {
        let clock = rig.clock();
        Measurement {
            format: MEASUREMENT_FORMAT,
            rig_version: env!("CARGO_PKG_VERSION").to_string(),
            rig: rig.describe(),
            clock: clock.name().to_string(),
            dry_run: false,
            label: String::new(),
            profile: profile.to_vec(),
            stroke_time,
            options: options.clone(),
            drive: None,
            epoch: clock.seconds(),
            start_counts: None,
            start_position: None,
            setpoints: vec![],
            samples: vec![],
            skipped_samples: 0,
            rest_time: None,
            final_position: None,
            final_counts: None,
            faults: vec![],
            safe_stop: None,
            link: None,
            completed: false,
        }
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
    play_profile(rig, profile, stroke_time, options, m)?;
    sample_until_rest(rig, options, m)?;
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
        clock.sleep_until_seconds(until.min(now + slice));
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

/// Plays `profile` (A per segment, `stroke_time` s in all) from
/// `lead_time` after now, sampling in between, then sets 0 A at the end of
/// the stroke: set points by the rig's clock, samples between them. Sets
/// `m.epoch` to the stroke start; set points and samples go into `m`.
///
/// Errors on the first failed exchange or violated limit; the caller
/// ([`replay`]) safe-stops.
fn play_profile<R: Rig + ?Sized>(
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

/// Samples the run-out at 0 A until the position has stayed within
/// `options.rest_tolerance` for `options.rest_window`; sets `m.rest_time`.
///
/// Errors with [`RigError::NoRest`] after `options.max_runout`, or on any
/// failed exchange or violated limit.
fn sample_until_rest<R: Rig + ?Sized>(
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
