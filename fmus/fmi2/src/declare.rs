//! Declaring a model's variables once: typed handles ([`Var`]), the [`crate::variables!`]
//! macro for a model's own variables and the [`crate::record!`] macro for a group of Real ports
//! that several FMUs share (declared once, used with each FMU's causality and wording).
//!
//! A variable is one struct field: its name, unit, causality and start value in an attribute,
//! its description the doc comment. The macro builds the [`VariableTable`] in field order (so
//! value references are the declaration order, as before), a struct of handles the model reads
//! and writes through, and, for parameter sets, a struct of values read in one call. Nothing is
//! looked up by index or by string.

use crate::model::Values;
use crate::variables::{
    Causality, Initial, Value, VarType, Variability, Variable, VariableTable, Vr,
};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::marker::PhantomData;

/// The value reference of a variable of type `T` (`f64`, `i32`, `bool` or `String`): what a
/// model keeps to read and write it in [`Values`]. A handle of one type cannot be used with
/// the accessors of another.
pub struct Var<T> {
    vr: Vr,
    _type: PhantomData<fn() -> T>,
}

impl<T> Var<T> {
    /// The handle of value reference `vr` (for hosts and tests that hold raw references).
    pub const fn new(vr: Vr) -> Self {
        Var {
            vr,
            _type: PhantomData,
        }
    }
    /// The value reference.
    pub const fn vr(self) -> Vr {
        self.vr
    }
}

impl<T> Clone for Var<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Var<T> {}
impl<T> PartialEq for Var<T> {
    fn eq(&self, o: &Self) -> bool {
        self.vr == o.vr
    }
}
impl<T> Eq for Var<T> {}
impl<T> fmt::Debug for Var<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Var({})", self.vr)
    }
}
impl<T> Serialize for Var<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.vr.serialize(s)
    }
}
impl<'de, T> Deserialize<'de> for Var<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let vr = Vr::deserialize(d)?;
        match VR_LIMIT.get() {
            Some(n) if vr >= n => Err(serde::de::Error::custom(format!(
                "value reference {vr} out of range (the FMU has {n} variables)"
            ))),
            _ => Ok(Var::new(vr)),
        }
    }
}

thread_local! {
    /// While a serialized FMU state is read: the number of variables of the instance that reads
    /// it. A model keeps its handles in its state, so a handle in untrusted bytes past the table
    /// would index out of bounds at the next get or step (found by fuzzing); it is refused here.
    static VR_LIMIT: std::cell::Cell<Option<Vr>> = const { std::cell::Cell::new(None) };
}

/// Runs `f` (a deserialization) with every handle it reads checked against `n` variables.
pub(crate) fn with_vr_limit<R>(n: usize, f: impl FnOnce() -> R) -> R {
    struct Reset(Option<Vr>);
    impl Drop for Reset {
        fn drop(&mut self) {
            VR_LIMIT.set(self.0);
        }
    }
    let _reset = Reset(VR_LIMIT.replace(Some(Vr::try_from(n).unwrap_or(Vr::MAX))));
    f()
}

/// Something that names a variable of type `T`: a raw value reference or a typed handle.
pub trait Ref<T> {
    /// The value reference.
    fn vr(self) -> Vr;
}
impl<T> Ref<T> for Vr {
    fn vr(self) -> Vr {
        self
    }
}
impl<T> Ref<T> for Var<T> {
    fn vr(self) -> Vr {
        self.vr
    }
}

/// The four FMI 2.0 base types as Rust types.
pub trait Scalar: Sized {
    /// The FMI type.
    const TYPE: VarType;
    /// As a start value.
    fn into_value(self) -> Value;
    /// The current value of `vr`.
    fn get(values: &Values, vr: Vr) -> Self;
    /// Sets the value of `vr`.
    fn set(values: &mut Values, vr: Vr, x: Self);
}

impl Scalar for f64 {
    const TYPE: VarType = VarType::Real;
    fn into_value(self) -> Value {
        Value::Real(self)
    }
    fn get(v: &Values, vr: Vr) -> Self {
        v.real(vr)
    }
    fn set(v: &mut Values, vr: Vr, x: Self) {
        v.set_real(vr, x)
    }
}
impl Scalar for i32 {
    const TYPE: VarType = VarType::Integer;
    fn into_value(self) -> Value {
        Value::Integer(self)
    }
    fn get(v: &Values, vr: Vr) -> Self {
        v.int(vr)
    }
    fn set(v: &mut Values, vr: Vr, x: Self) {
        v.set_int(vr, x)
    }
}
impl Scalar for bool {
    const TYPE: VarType = VarType::Boolean;
    fn into_value(self) -> Value {
        Value::Boolean(self)
    }
    fn get(v: &Values, vr: Vr) -> Self {
        v.boolean(vr)
    }
    fn set(v: &mut Values, vr: Vr, x: Self) {
        v.set_boolean(vr, x)
    }
}
impl Scalar for String {
    const TYPE: VarType = VarType::String;
    fn into_value(self) -> Value {
        Value::String(self)
    }
    fn get(v: &Values, vr: Vr) -> Self {
        v.string(vr).to_string()
    }
    fn set(v: &mut Values, vr: Vr, x: Self) {
        v.set_string(vr, &x)
    }
}

/// What a declared field holds in a values struct and in a handles struct: a scalar and its
/// [`Var`], or an indexed family (`Vec`, one element per index, nested for two indices).
pub trait Shape: Sized {
    /// The handle(s): `Var<T>`, `Vec<Var<T>>`, `Vec<Vec<Var<T>>>`.
    type Handle;
    /// The current value(s).
    fn read(h: &Self::Handle, values: &Values) -> Self;
}
impl<T: Scalar> Shape for T {
    type Handle = Var<T>;
    fn read(h: &Var<T>, values: &Values) -> T {
        T::get(values, h.vr)
    }
}
impl<S: Shape> Shape for Vec<S> {
    type Handle = Vec<S::Handle>;
    fn read(h: &Self::Handle, values: &Values) -> Self {
        h.iter().map(|x| S::read(x, values)).collect()
    }
}

/// How a variable is declared: its causality, variability and initial, with what each needs
/// (start value, direct feedthrough).
#[derive(Clone, Debug, PartialEq)]
pub enum Kind<T> {
    /// `causality="parameter" variability="fixed" initial="exact"` with its start value.
    Parameter(T),
    /// `causality="parameter" variability="tunable" initial="exact"`.
    Tunable(T),
    /// `causality="input" variability="continuous"` with its start value.
    Input(T),
    /// `causality="output" variability="continuous" initial="calculated"`, with the inputs it
    /// depends on directly within a step (empty: a function of the state only).
    Output(Vec<Vr>),
    /// `causality="calculatedParameter" variability="fixed" initial="calculated"`.
    Calculated,
    /// `causality="output" variability="constant" initial="exact"` with its value.
    Constant(T),
}

impl VariableTable {
    /// Declares one variable and returns its typed handle; the next free value reference is
    /// taken. The unit is kept for Real variables only (and not when empty).
    pub fn declare<T: Scalar>(
        &mut self,
        kind: Kind<T>,
        name: &str,
        unit: &str,
        desc: &str,
    ) -> Var<T> {
        use Causality as C;
        use Variability as V;
        let (causality, variability, initial, start, depends_on) = match kind {
            Kind::Parameter(x) => (
                C::Parameter,
                V::Fixed,
                Some(Initial::Exact),
                Some(x.into_value()),
                None,
            ),
            Kind::Tunable(x) => (
                C::Parameter,
                V::Tunable,
                Some(Initial::Exact),
                Some(x.into_value()),
                None,
            ),
            Kind::Input(x) => (C::Input, V::Continuous, None, Some(x.into_value()), None),
            Kind::Output(d) => (
                C::Output,
                V::Continuous,
                Some(Initial::Calculated),
                None,
                Some(d),
            ),
            Kind::Calculated => (
                C::CalculatedParameter,
                V::Fixed,
                Some(Initial::Calculated),
                None,
                None,
            ),
            Kind::Constant(x) => (
                C::Output,
                V::Constant,
                Some(Initial::Exact),
                Some(x.into_value()),
                None,
            ),
        };
        let var_type = T::TYPE;
        Var::new(self.add(Variable {
            name: name.to_string(),
            vr: 0,
            var_type,
            causality,
            variability,
            initial,
            start,
            unit: (!unit.is_empty() && var_type == VarType::Real).then(|| unit.to_string()),
            description: desc.to_string(),
            depends_on,
            initial_depends_on: None,
            range: crate::Range::default(),
        }))
    }
}

/// Whatever names variables, as a dependency list: a handle, a family, a record, a whole
/// handles struct (all its variables, in declaration order).
pub trait Deps {
    /// Appends the value references, in declaration order.
    fn push_to(&self, out: &mut Vec<Vr>);
}
impl<T> Deps for Var<T> {
    fn push_to(&self, out: &mut Vec<Vr>) {
        out.push(self.vr)
    }
}
impl Deps for Vr {
    fn push_to(&self, out: &mut Vec<Vr>) {
        out.push(*self)
    }
}
impl<D: Deps> Deps for Vec<D> {
    fn push_to(&self, out: &mut Vec<Vr>) {
        self.iter().for_each(|d| d.push_to(out))
    }
}
impl<D: Deps, const N: usize> Deps for [D; N] {
    fn push_to(&self, out: &mut Vec<Vr>) {
        self.iter().for_each(|d| d.push_to(out))
    }
}
impl<D: Deps + ?Sized> Deps for &D {
    fn push_to(&self, out: &mut Vec<Vr>) {
        (**self).push_to(out)
    }
}

/// The value references named by `d`, in order.
pub fn vrs_of(d: &impl Deps) -> Vec<Vr> {
    let mut out = Vec::new();
    d.push_to(&mut out);
    out
}

/// The indices of a family: a count `n` gives 1..=n (indices start at 1), a list of names
/// (`["L", "R"]`) gives the names.
pub trait Indices {
    /// One index.
    type Item: fmt::Display;
    /// The iterator over the indices.
    type Iter: Iterator<Item = Self::Item>;
    /// The indices in declaration order.
    fn indices(self) -> Self::Iter;
}
impl Indices for usize {
    type Item = usize;
    type Iter = std::ops::RangeInclusive<usize>;
    fn indices(self) -> Self::Iter {
        1..=self
    }
}
impl<const N: usize> Indices for [&'static str; N] {
    type Item = &'static str;
    type Iter = std::array::IntoIter<&'static str, N>;
    fn indices(self) -> Self::Iter {
        self.into_iter()
    }
}

/// A description from doc-comment lines: each line trimmed, empty lines dropped, joined with
/// one space (so a description may be wrapped over several `///` lines).
pub fn join_doc(lines: &[String]) -> String {
    let mut out = String::new();
    for l in lines.iter().map(|l| l.trim()).filter(|l| !l.is_empty()) {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(l);
    }
    out
}

/// A bound of a declared range: Real and Integer limits alike (an `i32` is exact in an `f64`).
pub fn bound(value: impl Into<f64>, exclusive: bool) -> crate::Bound {
    crate::Bound {
        value: value.into(),
        exclusive,
    }
}

/// Declares a model's variables once, as fields of a struct of handles (and optionally of a
/// struct of values): see `docs/fmi2.md` for the grammar and `fmus/oscillator` for an example.
///
/// ```ignore
/// fmi2::variables! {
///     /// Handles of the parameters, declared by `Params` below.
///     pub struct ParamVars(t, piers: usize);
///     /// The values of the parameters (read with `ParamVars::read`).
///     #[derive(Clone, Debug, PartialEq)]
///     pub struct Params {
///         /// Pier height
///         #[fmi(parameter, "pier[{p}].height", "m", for p in piers)]
///         pub pier_height: Vec<f64> = 50.0,
///         /// Pier Young's modulus (C40)
///         #[fmi(parameter, "pier.E", "Pa")]
///         pub pier_e: f64 = 3.25e10,
///     }
/// }
/// ```
///
/// Each field is `#[fmi(kind, "name", "unit", options…)] field: Type = start`:
/// - kind: `parameter`, `tunable`, `input`, `constant` (all with `= start`), `output`,
///   `calculated` (no start); Type `f64`, `i32`, `bool` or `String`;
/// - `for i in count` (once or twice): an indexed family, `Vec<T>` (`Vec<Vec<T>>`), the index
///   usable in the name, the description and the start value (`count` a number: 1..=count; or
///   a list of names);
/// - `desc = "…"`: the description, when the doc comment is for Rust readers only;
///   `text = expr`: a description computed at declaration;
/// - `depends = [a, b]` (outputs): the inputs it depends on directly; `initial = [a, b]`:
///   what its initial value depends on (any earlier field, family, record or handles struct);
/// - parameters (Real, Integer): `min = a` or `min > a` (exclusive), `max = b` or `max < b`,
///   written into the XML as `min`/`max` and checked by the layer at
///   `fmi2ExitInitializationMode` (and at each set of a tunable one while stepping); a Real
///   must also be finite unless `nonfinite = true`. Options come in this order.
///
/// A field `#[fmi(group)] field: Type = expr` is declared by the expression (a record, a
/// family of records, another handles struct); the table is the first name in the header.
#[macro_export]
macro_rules! variables {
    (
        $(#[$hattr:meta])* $hvis:vis struct $H:ident ($t:ident $(, $arg:ident : $aty:ty)* $(,)?);
        $(#[$vattr:meta])* $vvis:vis struct $V:ident {
            $(
                $(#[doc = $doc:literal])*
                #[fmi $spec:tt]
                $fvis:vis $field:ident : $ty:ty $(= $start:expr)?
            ),* $(,)?
        }
    ) => {
        $crate::variables! {
            $(#[$hattr])* $hvis struct $H ($t $(, $arg : $aty)*) {
                $( $(#[doc = $doc])* #[fmi $spec] $fvis $field : $ty $(= $start)? ),*
            }
        }
        $(#[$vattr])*
        $vvis struct $V {
            $( $(#[doc = $doc])* $fvis $field: $ty, )*
        }
        impl $V {
            /// Every variable at its start value.
            #[allow(unused_variables, clippy::redundant_clone)]
            pub fn start_values($($arg: $aty),*) -> Self {
                $V { $( $field: $crate::__start!($spec, $($start)?), )* }
            }
        }
        impl $H {
            /// The current values.
            pub fn read(&self, values: &$crate::Values) -> $V {
                $V { $( $field: <$ty as $crate::Shape>::read(&self.$field, values), )* }
            }
        }
    };
    (
        $(#[$hattr:meta])* $hvis:vis struct $H:ident ($t:ident $(, $arg:ident : $aty:ty)* $(,)?) {
            $(
                $(#[doc = $doc:literal])*
                #[fmi $spec:tt]
                $fvis:vis $field:ident : $ty:ty $(= $start:expr)?
            ),* $(,)?
        }
    ) => {
        $(#[$hattr])*
        #[derive(Clone, Debug, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        $hvis struct $H {
            $( $(#[doc = $doc])* $fvis $field: $crate::__handle_ty!($spec, $ty), )*
        }
        impl $H {
            /// Declares the variables in field order into the table; returns their handles.
            #[allow(unused_variables, clippy::redundant_clone, clippy::vec_init_then_push)]
            pub fn declare($t: &mut $crate::VariableTable $(, $arg: $aty)*) -> Self {
                $(
                    let $field = $crate::__declare!($t, $spec, $ty, [$($doc),*], $($start)?);
                )*
                $H { $($field),* }
            }
            /// A table holding these variables only, and their handles.
            #[allow(dead_code)]
            pub fn table($($arg: $aty),*) -> ($crate::VariableTable, Self) {
                let mut table = $crate::VariableTable::new();
                let handles = Self::declare(&mut table $(, $arg)*);
                (table, handles)
            }
        }
        impl $crate::Deps for $H {
            fn push_to(&self, out: &mut Vec<$crate::Vr>) {
                $( $crate::Deps::push_to(&self.$field, out); )*
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __handle_ty {
    ((group), $ty:ty) => {
        $ty
    };
    ($spec:tt, $ty:ty) => {
        <$ty as $crate::Shape>::Handle
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __start {
    (($kind:ident, $name:literal, $unit:literal, for $i:ident in $n:expr, for $j:ident in $m:expr $(, $($rest:tt)*)?), $start:expr) => {{
        let mut outer = Vec::new();
        for $i in $crate::Indices::indices($n) {
            let mut inner = Vec::new();
            for $j in $crate::Indices::indices($m) {
                inner.push($start);
            }
            outer.push(inner);
        }
        outer
    }};
    (($kind:ident, $name:literal, $unit:literal, for $i:ident in $n:expr $(, $($rest:tt)*)?), $start:expr) => {{
        let mut all = Vec::new();
        for $i in $crate::Indices::indices($n) {
            all.push($start);
        }
        all
    }};
    (($kind:ident, $name:literal, $unit:literal $(, $($rest:tt)*)?), $start:expr) => {
        $start
    };
}

/// One declaration: the family loops, then the kind.
#[doc(hidden)]
#[macro_export]
macro_rules! __declare {
    ($t:ident, (group), $ty:ty, [$($doc:literal),*], $e:expr) => { $e };
    ($t:ident, ($kind:ident, $name:literal, $unit:literal, for $i:ident in $n:expr, for $j:ident in $m:expr $(, $($opt:tt)*)?), $ty:ty, [$($doc:literal),*], $($start:expr)?) => {{
        let mut outer = Vec::new();
        for $i in $crate::Indices::indices($n) {
            let mut inner = Vec::new();
            for $j in $crate::Indices::indices($m) {
                inner.push($crate::__one!($t, $kind, $name, $unit, [$($doc),*], [$($start)?] $(, $($opt)*)?));
            }
            outer.push(inner);
        }
        outer
    }};
    ($t:ident, ($kind:ident, $name:literal, $unit:literal, for $i:ident in $n:expr $(, $($opt:tt)*)?), $ty:ty, [$($doc:literal),*], $($start:expr)?) => {{
        let mut all = Vec::new();
        for $i in $crate::Indices::indices($n) {
            all.push($crate::__one!($t, $kind, $name, $unit, [$($doc),*], [$($start)?] $(, $($opt)*)?));
        }
        all
    }};
    ($t:ident, ($kind:ident, $name:literal, $unit:literal $(, $($opt:tt)*)?), $ty:ty, [$($doc:literal),*], $($start:expr)?) => {
        $crate::__one!($t, $kind, $name, $unit, [$($doc),*], [$($start)?] $(, $($opt)*)?)
    };
}

/// One scalar variable: kind, description, dependencies.
#[doc(hidden)]
#[macro_export]
macro_rules! __one {
    (
        $t:ident, $kind:ident, $name:literal, $unit:literal, [$($doc:literal),*], [$($start:expr)?]
        $(, desc = $desc:literal)? $(, text = $text:expr)?
        $(, depends = [$($dep:expr),* $(,)?])? $(, initial = [$($idep:expr),* $(,)?])?
        $(, min = $min:expr)? $(, min > $gt:expr)? $(, max = $max:expr)? $(, max < $lt:expr)?
        $(, nonfinite = $nonfinite:expr)? $(,)?
    ) => {{
        let desc: String = $crate::__desc!([$($doc),*] $(, desc = $desc)? $(, text = $text)?);
        #[allow(unused_mut)]
        let mut deps: Vec<$crate::Vr> = Vec::new();
        $( $( $crate::Deps::push_to(&$dep, &mut deps); )* )?
        let var = $t.declare(
            $crate::__kind!($kind, deps, $($start)?),
            &format!($name),
            $unit,
            &desc,
        );
        #[allow(unused_mut)]
        let mut range = $crate::Range::default();
        $( range.min = Some($crate::declare::bound($min, false)); )?
        $( range.min = Some($crate::declare::bound($gt, true)); )?
        $( range.max = Some($crate::declare::bound($max, false)); )?
        $( range.max = Some($crate::declare::bound($lt, true)); )?
        $( range.nonfinite = $nonfinite; )?
        $t.set_range(var.vr(), range);
        $(
            let mut initial: Vec<$crate::Vr> = Vec::new();
            $( $crate::Deps::push_to(&$idep, &mut initial); )*
            $t.set_initial_dependencies(var.vr(), &initial);
        )?
        var
    }};
}

#[doc(hidden)]
#[macro_export]
macro_rules! __kind {
    (parameter, $deps:ident, $start:expr) => {
        $crate::Kind::Parameter($start)
    };
    (tunable, $deps:ident, $start:expr) => {
        $crate::Kind::Tunable($start)
    };
    (input, $deps:ident, $start:expr) => {
        $crate::Kind::Input($start)
    };
    (constant, $deps:ident, $start:expr) => {
        $crate::Kind::Constant($start)
    };
    (output, $deps:ident,) => {
        $crate::Kind::Output($deps)
    };
    (calculated, $deps:ident,) => {
        $crate::Kind::Calculated
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __desc {
    ([$($doc:literal),*], desc = $desc:literal) => { format!($desc) };
    ([$($doc:literal),*], text = $text:expr) => { String::from($text) };
    ([$($doc:literal),*]) => { $crate::declare::join_doc(&[$(format!($doc)),*]) };
}

/// A group of Real variables under one name prefix, generic over what each member holds: the
/// port records several FMUs share (`deck[i].uz|uy|…`). `R<f64>` holds values,
/// `R<Var<f64>>` handles, `R<&str>` one FMU's descriptions; member order is the declaration
/// order.
///
/// ```ignore
/// fmi2::record! {
///     /// Force on the deck at one fastener.
///     pub struct FastenerLoad { fz = "Fz": "N", fy = "Fy": "N", mx = "Mx": "N.m" }
/// }
/// ```
#[macro_export]
macro_rules! record {
    (
        $(#[$attr:meta])* $vis:vis struct $R:ident {
            $( $(#[doc = $doc:literal])* $m:ident $(= $mname:literal)? : $unit:literal ),* $(,)?
        }
    ) => {
        $(#[$attr])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        $vis struct $R<T = f64> {
            $( $(#[doc = $doc])* pub $m: T, )*
        }
        impl<T> $R<T> {
            /// Number of members.
            pub const LEN: usize = $crate::__count!($($m)*);
            /// Applies `f` to every member, in order.
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> $R<U> {
                $( let $m = f(self.$m); )*
                $R { $($m),* }
            }
            /// Pairs every member with the other record's.
            pub fn zip<U>(self, other: $R<U>) -> $R<(T, U)> {
                $R { $($m: (self.$m, other.$m)),* }
            }
            /// References to the members.
            pub fn as_ref(&self) -> $R<&T> {
                $R { $($m: &self.$m),* }
            }
            /// The members in order.
            pub fn into_array(self) -> [T; $crate::__count!($($m)*)] {
                [$(self.$m),*]
            }
            /// From the members in order.
            pub fn from_array(a: [T; $crate::__count!($($m)*)]) -> Self {
                let [$($m),*] = a;
                $R { $($m),* }
            }
            /// Every member `x`.
            pub fn splat(x: T) -> Self where T: Clone {
                $R { $($m: x.clone()),* }
            }
        }
        impl $R<&'static str> {
            /// The members' names (after the prefix and a dot).
            pub const NAMES: Self = $R { $($m: $crate::__member_name!($m $(, $mname)?)),* };
            /// The members' units.
            pub const UNITS: Self = $R { $($m: $unit),* };
        }
        impl $R<String> {
            /// The members' doc comments, as descriptions.
            pub fn docs() -> Self {
                $R { $($m: $crate::declare::join_doc(&[$($doc.to_string()),*])),* }
            }
        }
        impl $R<$crate::Var<f64>> {
            /// Declares `prefix.member` for every member, in order, each with its kind and
            /// description.
            pub fn declare(
                t: &mut $crate::VariableTable,
                prefix: &str,
                kind: $R<$crate::Kind<f64>>,
                desc: &$R<impl AsRef<str>>,
            ) -> Self {
                let names = $R::NAMES;
                $(
                    let $m = t.declare(
                        kind.$m,
                        &format!("{prefix}.{}", names.$m),
                        $unit,
                        desc.$m.as_ref(),
                    );
                )*
                $R { $($m),* }
            }
            /// Declares every member as an input with start value 0.
            pub fn inputs(t: &mut $crate::VariableTable, prefix: &str, desc: &$R<impl AsRef<str>>) -> Self {
                Self::declare(t, prefix, $R::splat($crate::Kind::Input(0.0)), desc)
            }
            /// Declares every member as an output without direct feedthrough.
            pub fn outputs(t: &mut $crate::VariableTable, prefix: &str, desc: &$R<impl AsRef<str>>) -> Self {
                Self::declare(t, prefix, $R::splat($crate::Kind::Output(Vec::new())), desc)
            }
            /// The current values.
            pub fn read(&self, v: &$crate::Values) -> $R<f64> {
                $R { $($m: v.real(self.$m)),* }
            }
            /// The inputs' values `tau` after the start of the step, through the host's
            /// derivatives where it set them.
            pub fn read_at(&self, v: &$crate::Values, tau: f64) -> $R<f64> {
                $R { $($m: v.real_at(self.$m, tau)),* }
            }
            /// The inputs' time derivatives over the coming step.
            pub fn der(&self, v: &$crate::Values) -> $R<f64> {
                $R { $($m: v.der(self.$m)),* }
            }
            /// Writes every member.
            pub fn write(&self, v: &mut $crate::Values, x: &$R<f64>) {
                $( v.set_real(self.$m, x.$m); )*
            }
        }
        impl<T: $crate::Deps> $crate::Deps for $R<T> {
            fn push_to(&self, out: &mut Vec<$crate::Vr>) {
                $( self.$m.push_to(out); )*
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __member_name {
    ($m:ident) => {
        stringify!($m)
    };
    ($m:ident, $name:literal) => {
        $name
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __count {
    () => { 0usize };
    ($head:ident $($tail:ident)*) => { 1usize + $crate::__count!($($tail)*) };
}
