//! The variable table: each model declares its variables once, and both the binary's
//! get/set checks and `modelDescription.xml` are derived from it.

use serde::{Deserialize, Serialize};

/// Value reference. One counter over all types, so a reference is unique in the whole FMU
/// (FMI 2.0 only asks uniqueness per type; a global one is simpler for hosts and for us).
pub type Vr = u32;

/// FMI 2.0 `causality`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Causality {
    /// Set by the host before or at initialization (tunable ones also while stepping).
    Parameter,
    /// Computed by the model from parameters; read-only.
    CalculatedParameter,
    /// Set by the host at every communication point.
    Input,
    /// Computed by the model; read by the host.
    Output,
    /// Internal; may be read for inspection.
    Local,
    /// The independent variable (time).
    Independent,
}

/// FMI 2.0 `variability`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialization.
    Fixed,
    /// Changes only when the host sets it between steps.
    Tunable,
    /// Changes at discrete times only.
    Discrete,
    /// Changes continuously in time (Real only).
    Continuous,
}

/// FMI 2.0 `initial`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Initial {
    /// The start value is the initial value.
    Exact,
    /// The start value is a guess the model may change during initialization.
    Approx,
    /// The model computes the initial value; no start value.
    Calculated,
}

/// The four FMI 2.0 base types.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum VarType {
    /// `fmi2Real`, a double.
    Real,
    /// `fmi2Integer`, a 32-bit int.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`, UTF-8 here.
    String,
}

/// A start value; its variant fixes the variable's type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Value {
    /// A Real value.
    Real(f64),
    /// An Integer value.
    Integer(i32),
    /// A Boolean value.
    Boolean(bool),
    /// A String value.
    String(String),
}

impl Value {
    /// The type this value belongs to.
    pub fn var_type(&self) -> VarType {
        match self {
            Value::Real(_) => VarType::Real,
            Value::Integer(_) => VarType::Integer,
            Value::Boolean(_) => VarType::Boolean,
            Value::String(_) => VarType::String,
        }
    }
}

/// One scalar variable, as `<ScalarVariable>` describes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variable {
    /// The variable's name (`name` attribute), unique in the model.
    pub name: String,
    /// Its value reference.
    pub vr: Vr,
    /// Its base type.
    pub var_type: VarType,
    /// Its causality.
    pub causality: Causality,
    /// Its variability.
    pub variability: Variability,
    /// `None` where the standard forbids the attribute (inputs, independent).
    pub initial: Option<Initial>,
    /// Required for inputs and for `initial` exact/approx; forbidden for `calculated`.
    pub start: Option<Value>,
    /// Unit name (see [`crate::units`]); Real only.
    pub unit: Option<String>,
    /// The `description` attribute (may be empty).
    pub description: String,
    /// Outputs only: the inputs this output depends on *directly* within a step (feedthrough).
    /// `Some(vec![])` means no direct dependence (the output is a function of the state only).
    pub depends_on: Option<Vec<Vr>>,
    /// Initial unknowns only: the inputs and exact/approx parameters the initial value depends on.
    /// `None` means "depends on all of them", which is always correct, only less precise.
    pub initial_depends_on: Option<Vec<Vr>>,
    /// Parameters (Real, Integer): the values the model accepts, written as `min`/`max` and
    /// checked by the layer before the model sees them ([`Range::check`]). Left out of the
    /// serialized table when unbounded, so a table without ranges keeps its GUID.
    #[serde(default, skip_serializing_if = "Range::is_default")]
    pub range: Range,
}

/// One end of a [`Range`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bound {
    /// The limit.
    pub value: f64,
    /// The limit itself is refused (`> 0` for a length): FMI's `min`/`max` are inclusive, so
    /// the XML gives the nearest double inside instead ([`Range::xml_min`]).
    pub exclusive: bool,
}

/// The values a parameter accepts: optional lower and upper bounds and, for a Real, whether
/// ±∞ and NaN are accepted (never by default: no physical parameter is meant to be one, and a
/// NaN passes every comparison-based check the model might make).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Lower bound.
    pub min: Option<Bound>,
    /// Upper bound.
    pub max: Option<Bound>,
    /// A Real may also be non-finite (then only the bounds are checked, and NaN passes them).
    pub nonfinite: bool,
}

impl Range {
    /// No bound, finite values only.
    pub fn is_default(&self) -> bool {
        *self == Range::default()
    }

    /// Whether `x` is accepted. Written so that NaN fails every bound (it compares false).
    pub fn contains(&self, x: f64) -> bool {
        if x.is_nan() && self.nonfinite {
            return true;
        }
        let above_min = self
            .min
            .is_none_or(|b| x > b.value || (!b.exclusive && x == b.value));
        let below_max = self
            .max
            .is_none_or(|b| x < b.value || (!b.exclusive && x == b.value));
        above_min && below_max && (x.is_finite() || self.nonfinite)
    }

    /// The `min` attribute: the smallest accepted double.
    pub fn xml_min(&self) -> Option<f64> {
        self.min.map(|b| {
            if b.exclusive {
                b.value.next_up()
            } else {
                b.value
            }
        })
    }

    /// The `max` attribute: the largest accepted double.
    pub fn xml_max(&self) -> Option<f64> {
        self.max.map(|b| {
            if b.exclusive {
                b.value.next_down()
            } else {
                b.value
            }
        })
    }
}

/// Interval notation, `inf` for a missing bound: `(0, inf)`, `[0, 1]`, `finite` for none.
impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.min.is_none() && self.max.is_none() {
            return f.write_str(if self.nonfinite {
                "any value"
            } else {
                "finite values"
            });
        }
        match self.min {
            Some(b) => write!(f, "{}{}", if b.exclusive { '(' } else { '[' }, b.value)?,
            None => f.write_str("(-inf")?,
        }
        match self.max {
            Some(b) => write!(f, ", {}{}", b.value, if b.exclusive { ')' } else { ']' }),
            None => f.write_str(", inf)"),
        }
    }
}

impl Variable {
    /// Whether the layer checks this variable's values against [`Variable::range`]: Real and
    /// Integer parameters (Boolean and String ones have no range).
    pub fn range_checked(&self) -> bool {
        self.causality == Causality::Parameter
            && matches!(self.var_type, VarType::Real | VarType::Integer)
    }

    /// `None` when `x` is in the range; otherwise the refusal, naming the parameter, the
    /// value and the range, e.g. `pier[1].height = -50 is outside its range (0, inf) m`.
    pub fn out_of_range(&self, x: f64) -> Option<String> {
        if self.range.contains(x) {
            return None;
        }
        let unit = match self.unit.as_deref() {
            Some(u) if u != "1" => format!(" {u}"),
            _ => String::new(),
        };
        Some(format!(
            "parameter {} = {x} is outside its range {}{unit}",
            self.name, self.range
        ))
    }

    /// Whether the host may set this variable in the given phase (FMI 2.0 §4.2.4, footnotes
    /// 1, 3 and 6 of the Co-Simulation state table).
    pub fn settable_in(&self, phase: Phase) -> bool {
        if self.variability == Variability::Constant {
            return false;
        }
        let exact = self.initial == Some(Initial::Exact);
        let approx = self.initial == Some(Initial::Approx);
        let input = self.causality == Causality::Input;
        match phase {
            Phase::Instantiated => exact || approx || input,
            Phase::Initialization => exact || input,
            Phase::Stepping => {
                input
                    || (self.causality == Causality::Parameter
                        && self.variability == Variability::Tunable)
            }
        }
    }
}

/// The three phases in which the standard lets a host set values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// After fmi2Instantiate, before fmi2EnterInitializationMode.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    Initialization,
    /// After initialization (stepping).
    Stepping,
}

/// The variables of one model, in declaration order; value references are assigned 0, 1, 2, …
/// in that order, so `vr` is also the index into [`crate::Values`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VariableTable {
    vars: Vec<Variable>,
}

impl VariableTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// All variables in value-reference order.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// The variable with this value reference, if any.
    pub fn get(&self, vr: Vr) -> Option<&Variable> {
        self.vars.get(vr as usize)
    }

    /// The value reference of the variable called `name`.
    pub fn vr(&self, name: &str) -> Option<Vr> {
        self.vars.iter().find(|v| v.name == name).map(|v| v.vr)
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.vars.len()
    }

    /// Whether the table has no variable.
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }

    /// Adds a fully specified variable; its `vr` is overwritten with the next free reference.
    /// Panics on a duplicate name, which is a programming error of the model.
    pub fn add(&mut self, mut v: Variable) -> Vr {
        assert!(
            self.vr(&v.name).is_none(),
            "duplicate variable name {}",
            v.name
        );
        v.vr = self.vars.len() as Vr;
        let vr = v.vr;
        self.vars.push(v);
        vr
    }

    fn base(
        name: &str,
        causality: Causality,
        variability: Variability,
        initial: Option<Initial>,
        start: Option<Value>,
        unit: &str,
        description: &str,
    ) -> Variable {
        let var_type = start.as_ref().map(Value::var_type).unwrap_or(VarType::Real);
        Variable {
            name: name.to_string(),
            vr: 0,
            var_type,
            causality,
            variability,
            initial,
            start,
            unit: (!unit.is_empty() && var_type == VarType::Real).then(|| unit.to_string()),
            description: description.to_string(),
            depends_on: None,
            initial_depends_on: None,
            range: Range::default(),
        }
    }

    /// A fixed Real parameter (settable before and during initialization).
    pub fn parameter(&mut self, name: &str, start: f64, unit: &str, description: &str) -> Vr {
        self.parameter_value(name, Value::Real(start), unit, description)
    }

    /// A fixed parameter of any type.
    pub fn parameter_value(
        &mut self,
        name: &str,
        start: Value,
        unit: &str,
        description: &str,
    ) -> Vr {
        self.add(Self::base(
            name,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            Some(start),
            unit,
            description,
        ))
    }

    /// A tunable Real parameter (also settable between steps).
    pub fn tunable(&mut self, name: &str, start: f64, unit: &str, description: &str) -> Vr {
        self.add(Self::base(
            name,
            Causality::Parameter,
            Variability::Tunable,
            Some(Initial::Exact),
            Some(Value::Real(start)),
            unit,
            description,
        ))
    }

    /// A continuous Real input with its start value.
    pub fn input(&mut self, name: &str, start: f64, unit: &str, description: &str) -> Vr {
        self.add(Self::base(
            name,
            Causality::Input,
            Variability::Continuous,
            None,
            Some(Value::Real(start)),
            unit,
            description,
        ))
    }

    /// A continuous Real output, computed by the model. `feedthrough` lists the inputs that
    /// affect it within the same communication point (empty: it depends on the state only).
    pub fn output(&mut self, name: &str, unit: &str, description: &str, feedthrough: &[Vr]) -> Vr {
        let mut v = Self::base(
            name,
            Causality::Output,
            Variability::Continuous,
            Some(Initial::Calculated),
            None,
            unit,
            description,
        );
        v.depends_on = Some(feedthrough.to_vec());
        self.add(v)
    }

    /// A calculated parameter (fixed, computed at initialization from the parameters and the
    /// layout), e.g. a natural frequency or a port's position.
    pub fn calculated(&mut self, name: &str, unit: &str, description: &str) -> Vr {
        self.add(Self::base(
            name,
            Causality::CalculatedParameter,
            Variability::Fixed,
            Some(Initial::Calculated),
            None,
            unit,
            description,
        ))
    }

    /// A constant Real output, known when the table is built (e.g. a position fixed by the layout).
    pub fn constant(&mut self, name: &str, value: f64, unit: &str, description: &str) -> Vr {
        self.add(Self::base(
            name,
            Causality::Output,
            Variability::Constant,
            Some(Initial::Exact),
            Some(Value::Real(value)),
            unit,
            description,
        ))
    }

    /// Restricts the initial-value dependencies of an output or calculated parameter
    /// (`<InitialUnknowns>`); without this call the XML says "depends on every known".
    pub fn set_initial_dependencies(&mut self, vr: Vr, deps: &[Vr]) {
        self.vars[vr as usize].initial_depends_on = Some(deps.to_vec());
    }

    /// Gives a parameter its range (see [`Range`]).
    pub fn set_range(&mut self, vr: Vr, range: Range) {
        self.vars[vr as usize].range = range;
    }

    /// Checks the table against the rules of FMI 2.0 §2.2.7 that a model can get wrong:
    /// causality/variability/initial combinations and start-value presence.
    pub fn validate(&self) -> Result<(), String> {
        use Causality as C;
        use Variability as V;
        for v in &self.vars {
            let bad = |why: &str| Err(format!("variable {}: {why}", v.name));
            match (v.causality, v.variability) {
                (C::Parameter, V::Fixed | V::Tunable) => {
                    if !matches!(v.initial, Some(Initial::Exact) | None) {
                        return bad("a parameter must have initial=exact");
                    }
                }
                (C::CalculatedParameter, V::Fixed | V::Tunable) => {
                    if matches!(v.initial, Some(Initial::Exact)) {
                        return bad("a calculated parameter cannot have initial=exact");
                    }
                }
                (C::Input, V::Discrete | V::Continuous) => {
                    if v.initial.is_some() {
                        return bad("an input has no initial attribute");
                    }
                    if v.start.is_none() {
                        return bad("an input needs a start value");
                    }
                }
                (C::Output, V::Constant) => {
                    if v.initial != Some(Initial::Exact) || v.start.is_none() {
                        return bad("a constant output needs initial=exact and a start value");
                    }
                }
                (C::Output | C::Local, V::Discrete | V::Continuous) => {}
                (C::Local, V::Constant | V::Fixed | V::Tunable) => {}
                (C::Independent, V::Continuous) => {}
                (c, var) => return bad(&format!("{c:?} cannot be {var:?}")),
            }
            match v.initial {
                Some(Initial::Calculated) if v.start.is_some() => {
                    return bad("initial=calculated forbids a start value");
                }
                Some(Initial::Exact | Initial::Approx) if v.start.is_none() => {
                    return bad("initial=exact/approx needs a start value");
                }
                _ => {}
            }
            if let Some(s) = &v.start
                && s.var_type() != v.var_type
            {
                return bad("start value of the wrong type");
            }
            if !v.range.is_default() && !v.range_checked() {
                return bad("only Real and Integer parameters have a range");
            }
            let start = match v.start {
                Some(Value::Real(x)) => Some(x),
                Some(Value::Integer(x)) => Some(f64::from(x)),
                _ => None,
            };
            if let Some(x) = start.filter(|_| v.range_checked())
                && let Some(why) = v.out_of_range(x)
            {
                return bad(&format!("the start value is refused: {why}"));
            }
            if let Some(deps) = v.depends_on.iter().chain(&v.initial_depends_on).next() {
                for d in deps {
                    if self.get(*d).is_none() {
                        return bad(&format!("dependency on unknown value reference {d}"));
                    }
                }
            }
        }
        Ok(())
    }
}
