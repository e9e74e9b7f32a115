//! One unit as the master drives it: its connected inputs and read outputs by type, and the
//! one place where an input's value and derivative for a step are decided.

use std::time::{Duration, Instant};

use anyhow::{Result, bail};

use super::{Kind, Run, Slave, Terminated};

/// Positions of the non-Real entries of a unit's inputs or outputs, by type, with their value
/// references (`None` in [`Unit`] when all are Real: the common case takes one call).
#[derive(Default)]
pub(super) struct Split {
    real: Vec<usize>,
    real_vr: Vec<u32>,
    int: Vec<usize>,
    int_vr: Vec<u32>,
    boolean: Vec<usize>,
    bool_vr: Vec<u32>,
}

impl Split {
    fn of(kinds: &[Kind], vrs: &[u32]) -> Option<Split> {
        if kinds.iter().all(|&k| k == Kind::Real) {
            return None;
        }
        let mut s = Split::default();
        for (i, (&k, &vr)) in kinds.iter().zip(vrs).enumerate() {
            let (pos, v) = match k {
                Kind::Real => (&mut s.real, &mut s.real_vr),
                Kind::Integer => (&mut s.int, &mut s.int_vr),
                Kind::Boolean => (&mut s.boolean, &mut s.bool_vr),
            };
            pos.push(i);
            v.push(vr);
        }
        Some(s)
    }
}

pub(super) struct Unit {
    pub(super) slave: Box<dyn Slave>,
    pub(super) linear: bool,
    pub(super) in_vr: Vec<u32>,
    pub(super) in_kind: Vec<Kind>,
    pub(super) in_split: Option<Split>,
    /// Per input: interpolated (Real input of a unit with linear inputs).
    pub(super) interp: Vec<bool>,
    pub(super) in_conn: Vec<usize>,
    /// `in_conn` as runs: inputs `a..a+len` are connections `b..b+len`.
    pub(super) in_runs: Vec<Run>,
    pub(super) in_val: Vec<f64>,
    pub(super) in_der: Vec<f64>,
    pub(super) out_vr: Vec<u32>,
    pub(super) out_kind: Vec<Kind>,
    pub(super) out_split: Option<Split>,
    pub(super) out_name: Vec<String>,
    pub(super) out_val: Vec<f64>,
    pub(super) stepped: bool,
    /// Set when the unit ended the simulation at the end of its step ([`Unit::advance`]).
    pub(super) ended: Option<Terminated>,
    /// `master.on_discard = "end"`: a step discarded without fmi2Terminated ends the run.
    pub(super) end_on_discard: bool,
    /// Wall time in setting inputs and reading outputs (instrumentation).
    pub(super) exchange_time: Duration,
    /// The part of `exchange_time` inside the unit's own set and get calls.
    pub(super) call_time: Duration,
}

/// The rule of [`Unit::set_input`]: (value, derivative) of an input for the coming step.
#[inline]
fn input_rule(interp: bool, at_start: f64, change: f64, held: f64, h: f64) -> (f64, f64) {
    if interp {
        (at_start, change / h)
    } else {
        (held, 0.0)
    }
}

/// xᵢ /= h for every element.
fn divide_all(xs: &mut [f64], h: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX.
        return unsafe { divide_all_avx(xs, h) };
    }
    xs.iter_mut().for_each(|x| *x /= h);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn divide_all_avx(xs: &mut [f64], h: f64) {
    xs.iter_mut().for_each(|x| *x /= h);
}

impl Unit {
    pub(super) fn new(slave: Box<dyn Slave>) -> Unit {
        Unit {
            slave,
            linear: false,
            in_vr: vec![],
            in_kind: vec![],
            in_split: None,
            interp: vec![],
            in_conn: vec![],
            in_runs: vec![],
            in_val: vec![],
            in_der: vec![],
            out_vr: vec![],
            out_kind: vec![],
            out_split: None,
            out_name: vec![],
            out_val: vec![],
            stepped: false,
            ended: None,
            end_on_discard: false,
            exchange_time: Duration::ZERO,
            call_time: Duration::ZERO,
        }
    }

    pub(super) fn out_pos(&mut self, vr: u32, name: &str, kind: Kind) -> Result<usize> {
        if let Some(p) = self.out_vr.iter().position(|&v| v == vr) {
            if self.out_kind[p] != kind {
                bail!(
                    "{}.{name} is read as {:?} and as {kind:?}",
                    self.slave.name(),
                    self.out_kind[p]
                );
            }
            Ok(p)
        } else {
            self.out_vr.push(vr);
            self.out_kind.push(kind);
            self.out_name.push(name.to_string());
            self.out_val.push(0.0);
            Ok(self.out_vr.len() - 1)
        }
    }

    /// Groups the inputs and outputs by type once the connections and records are known.
    pub(super) fn finish(&mut self) {
        self.in_split = Split::of(&self.in_kind, &self.in_vr);
        self.out_split = Split::of(&self.out_kind, &self.out_vr);
        self.interp = self
            .in_kind
            .iter()
            .map(|&k| self.linear && k == Kind::Real)
            .collect();
        self.in_runs = super::runs(self.in_conn.iter().enumerate().map(|(j, &c)| (0, j, c)));
    }

    /// Reads the outputs and checks that they are finite.
    pub(super) fn read_outputs(&mut self, t: f64) -> Result<()> {
        self.read_values()?;
        self.check_finite(t)
    }

    /// Reads the outputs (Integer and Boolean ones as numbers).
    fn read_values(&mut self) -> Result<()> {
        if self.out_vr.is_empty() {
            return Ok(());
        }
        match &self.out_split {
            None => self.slave.get_real(&self.out_vr, &mut self.out_val)?,
            Some(s) => {
                if !s.real.is_empty() {
                    let mut r = vec![0.0; s.real.len()];
                    self.slave.get_real(&s.real_vr, &mut r)?;
                    for (&p, v) in s.real.iter().zip(r) {
                        self.out_val[p] = v;
                    }
                }
                if !s.int.is_empty() {
                    let mut r = vec![0; s.int.len()];
                    self.slave.get_integer(&s.int_vr, &mut r)?;
                    for (&p, v) in s.int.iter().zip(r) {
                        self.out_val[p] = v as f64;
                    }
                }
                if !s.boolean.is_empty() {
                    let mut r = vec![false; s.boolean.len()];
                    self.slave.get_boolean(&s.bool_vr, &mut r)?;
                    for (&p, v) in s.boolean.iter().zip(r) {
                        self.out_val[p] = if v { 1.0 } else { 0.0 };
                    }
                }
            }
        }
        Ok(())
    }

    /// Refuses a non-finite output, naming it (at time `t`, with the unit's recent log).
    fn check_finite(&self, t: f64) -> Result<()> {
        // Without an early exit the check vectorizes; the name is looked for only when needed.
        if !self
            .out_val
            .iter()
            .fold(false, |bad, v| bad | !v.is_finite())
        {
            return Ok(());
        }
        for (v, name) in self.out_val.iter().zip(&self.out_name) {
            if !v.is_finite() {
                let mut msg = format!("{}: output {name} is {v} at t = {t} s", self.slave.name());
                for l in self.slave.recent_log() {
                    msg.push_str(&format!("\n    {l}"));
                }
                bail!(msg);
            }
        }
        Ok(())
    }

    fn write_inputs(&mut self) -> Result<()> {
        if self.in_vr.is_empty() {
            return Ok(());
        }
        self.write_values()?;
        if self.linear {
            match &self.in_split {
                None => self
                    .slave
                    .set_real_input_derivatives(&self.in_vr, &self.in_der)?,
                Some(s) if !s.real.is_empty() => {
                    let d: Vec<f64> = s.real.iter().map(|&p| self.in_der[p]).collect();
                    self.slave.set_real_input_derivatives(&s.real_vr, &d)?
                }
                Some(_) => {}
            }
        }
        Ok(())
    }

    /// Sets the input values (Integer inputs rounded, Boolean ones true unless 0).
    pub(super) fn write_values(&mut self) -> Result<()> {
        match &self.in_split {
            None => self.slave.set_real(&self.in_vr, &self.in_val),
            Some(s) => {
                if !s.real.is_empty() {
                    let v: Vec<f64> = s.real.iter().map(|&p| self.in_val[p]).collect();
                    self.slave.set_real(&s.real_vr, &v)?;
                }
                if !s.int.is_empty() {
                    let v: Vec<i32> = s
                        .int
                        .iter()
                        .map(|&p| self.in_val[p].round() as i32)
                        .collect();
                    self.slave.set_integer(&s.int_vr, &v)?;
                }
                if !s.boolean.is_empty() {
                    let v: Vec<bool> = s.boolean.iter().map(|&p| self.in_val[p] != 0.0).collect();
                    self.slave.set_boolean(&s.bool_vr, &v)?;
                }
                Ok(())
            }
        }
    }

    /// Input `j` for the coming step, the one rule every scheme and the initial coupling use:
    /// an interpolated input starts at `at_start` and changes by `change` over the step of h
    /// seconds; any other input holds `held`.
    #[inline]
    pub(super) fn set_input(&mut self, j: usize, at_start: f64, change: f64, held: f64, h: f64) {
        (self.in_val[j], self.in_der[j]) = input_rule(self.interp[j], at_start, change, held, h);
    }

    /// Every input for the coming step from the exchange at its start, `cur`, and the iterate
    /// at its end, `x` (indexed by connection): [`Unit::set_input`] with at_start = cur,
    /// change = x − cur, held = x, for every input.
    #[inline]
    pub(super) fn set_inputs_between(&mut self, cur: &[f64], x: &[f64], h: f64) {
        // The changes first and then their divisions by h, over contiguous values, where they
        // vectorize (4 lanes with AVX): the same numbers as `input_rule` (a held input's 0/h is
        // 0), in 0.6 of the time of one loop dividing element by element.
        for r in &self.in_runs {
            let (j, c) = (r.a..r.a + r.len, r.b..r.b + r.len);
            for ((((val, der), &interp), &xc), &cc) in self.in_val[j.clone()]
                .iter_mut()
                .zip(&mut self.in_der[j.clone()])
                .zip(&self.interp[j])
                .zip(&x[c.clone()])
                .zip(&cur[c])
            {
                (*val, *der) = input_rule(interp, cc, xc - cc, xc, 1.0);
            }
        }
        divide_all(&mut self.in_der, h);
    }

    /// Inputs (already in in_val/in_der) → step → outputs.
    pub(super) fn advance(&mut self, t: f64, h: f64) -> Result<()> {
        let t0 = Instant::now();
        self.write_inputs()?;
        let t1 = Instant::now();
        if let Err(e) = self.slave.do_step(t, h) {
            let end = match e.downcast::<Terminated>() {
                Ok(end) => end,
                // The FMU could not complete the step: its state is not that of the grid, so
                // the run ends at the step's start.
                Err(e) if self.end_on_discard && crate::fmu::is_discarded_step(&e) => {
                    return Err(Terminated {
                        instance: self.slave.name().to_string(),
                        time: t,
                        signal: super::EndSignal::Discard,
                    }
                    .into());
                }
                Err(e) => return Err(e),
            };
            // Ended at the step's end (to 1e-6 h, finer than the time grid resolves:
            // Settings::validate): the step is complete and its outputs are read as any
            // other's. Ended within it: the state is off the grid, so the run ends at t.
            if end.time < t + h - 1e-6 * h {
                return Err(end.into());
            }
            self.ended = Some(end);
        }
        let t2 = Instant::now();
        let r = self.read_values();
        let t3 = Instant::now();
        // Setting the inputs is nothing but the unit's calls, unless inputs of several types
        // are gathered into arrays first (rare; counted with the calls).
        self.call_time += (t1 - t0) + (t3 - t2);
        let r = r.and_then(|_| self.check_finite(t + h));
        self.exchange_time += (t1 - t0) + t2.elapsed();
        r
    }
}
