//! List items: their types (`List<T>`, binary layouts), number tokens,
//! the compact accumulation of list items, and binary decoding.

use super::lex::starts_number;
use super::value::Value;
use super::Arch;

/// The type of a list's items, for typed (`List<T>`) and binary lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Elem {
    Label,
    Scalar,
    /// n scalars in parentheses: vector (3), vector2D (2), sphericalTensor
    /// (1), symmTensor (6), tensor (9).
    Tuple(usize),
}

impl Elem {
    /// The item type named in `List<T>`; `None` for types OpenFOAM writes
    /// as text even in binary files (words, strings, lists of lists).
    pub fn from_type(t: &str) -> Option<Elem> {
        Some(match t {
            "label" => Elem::Label,
            "scalar" => Elem::Scalar,
            "vector" | "point" => Elem::Tuple(3),
            "vector2D" => Elem::Tuple(2),
            "sphericalTensor" => Elem::Tuple(1),
            "symmTensor" => Elem::Tuple(6),
            "tensor" => Elem::Tuple(9),
            _ => return None,
        })
    }

    /// The item type of the top-level list of a file of this class.
    pub fn from_class(class: &str) -> Option<Elem> {
        match class {
            "labelList" | "faceCompactList" | "cellSet" | "faceSet" | "pointSet" | "labelField" => Some(Elem::Label),
            "scalarField" => Some(Elem::Scalar),
            "vectorField" | "pointField" => Some(Elem::Tuple(3)),
            _ => None,
        }
    }

    pub fn bytes(self, arch: Arch) -> usize {
        match self {
            Elem::Label => arch.label_bytes,
            Elem::Scalar => arch.scalar_bytes,
            Elem::Tuple(n) => n * arch.scalar_bytes,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Elem::Label => "label",
            Elem::Scalar => "scalar",
            Elem::Tuple(3) => "vector",
            Elem::Tuple(2) => "vector2D",
            Elem::Tuple(1) => "sphericalTensor",
            Elem::Tuple(6) => "symmTensor",
            Elem::Tuple(_) => "tensor",
        }
    }

    /// Whether `v` is an item of this type.
    pub fn accepts(self, v: &Value) -> bool {
        match (self, v) {
            (Elem::Label, Value::Num(x)) => x.fract() == 0.0,
            (Elem::Scalar, Value::Num(_)) => true,
            (Elem::Tuple(n), Value::Scalars(s)) => s.len() == n,
            _ => false,
        }
    }
}

/// `Some(t)` if `v` is a `List<t>` word.
pub(super) fn list_type(v: &Value) -> Option<&str> {
    match v {
        Value::Word(w) => w.strip_prefix("List<")?.strip_suffix('>'),
        _ => None,
    }
}

/// A number token, or `None` if `run` is not one (an integer beyond 2^53
/// stays a word so that no digit is lost). `nan`, `inf` and `infinity`
/// (any case, signed or not) are numbers, as OpenFOAM writes them.
pub(super) fn number(run: &str) -> Option<f64> {
    let first = *run.as_bytes().first()?;
    if !starts_number(first) && !matches!(run.to_ascii_lowercase().as_str(), "nan" | "inf" | "infinity") {
        return None;
    }
    let x: f64 = run.parse().ok()?;
    let digits = run.trim_start_matches(['-', '+']);
    if !digits.is_empty() && digits.bytes().all(|c| c.is_ascii_digit()) && x.abs() > 9_007_199_254_740_992.0 {
        return None;
    }
    Some(x)
}

/// The items of a list as it is filled: numbers and vectors stay compact.
pub(super) enum Acc {
    Nums(Vec<f64>),
    Vecs(Vec<[f64; 3]>),
    Gen(Vec<Value>),
}

impl Acc {
    pub fn push(&mut self, v: Value) {
        match (&mut *self, v) {
            (Acc::Nums(n), Value::Num(x)) => n.push(x),
            (Acc::Vecs(vs), Value::Scalars(s)) if s.len() == 3 => vs.push([s[0], s[1], s[2]]),
            (Acc::Nums(n), Value::Scalars(s)) if n.is_empty() && s.len() == 3 => {
                *self = Acc::Vecs(vec![[s[0], s[1], s[2]]]);
            }
            (Acc::Gen(g), v) => g.push(v),
            (_, v) => {
                let mut g = self.take_general();
                g.push(v);
                *self = Acc::Gen(g);
            }
        }
    }

    pub fn push_vec(&mut self, v: [f64; 3]) {
        match self {
            Acc::Vecs(vs) => vs.push(v),
            Acc::Nums(n) if n.is_empty() => *self = Acc::Vecs(vec![v]),
            _ => self.push(Value::Scalars(v.to_vec())),
        }
    }

    fn take_general(&mut self) -> Vec<Value> {
        match std::mem::replace(self, Acc::Gen(Vec::new())) {
            Acc::Nums(n) => n.into_iter().map(Value::Num).collect(),
            Acc::Vecs(v) => v.into_iter().map(|x| Value::Scalars(x.to_vec())).collect(),
            Acc::Gen(g) => g,
        }
    }

    pub fn finish(self) -> Value {
        match self {
            Acc::Nums(n) if n.is_empty() => Value::List(Vec::new()),
            Acc::Nums(n) => Value::Scalars(n),
            Acc::Vecs(v) => Value::Vectors(v),
            Acc::Gen(g) => Value::list(g),
        }
    }
}

/// The number of items of a list value, as its count says: a dictionary
/// right after a word or string is one item with it, as in polyMesh/boundary
/// (`1(walls { type wall; })`).
pub(super) fn list_len(v: &Value) -> usize {
    match v {
        Value::Scalars(s) => s.len(),
        Value::Vectors(s) => s.len(),
        Value::List(s) => {
            let named = s.windows(2).filter(|w| matches!(w, [Value::Word(_) | Value::Str(_), Value::Dict(_)])).count();
            s.len() - named
        }
        _ => 1,
    }
}

/// Decode `n` binary items of type `e` from `bytes`.
pub(super) fn decode(bytes: &[u8], n: usize, e: Elem, arch: Arch) -> Value {
    if n == 0 {
        return Value::List(Vec::new());
    }
    let word = |b: &[u8]| -> f64 {
        let mut a = [0u8; 8];
        a[..b.len()].copy_from_slice(b);
        if arch.big_endian {
            a[..b.len()].reverse();
        }
        match (b.len(), e) {
            (4, Elem::Label) => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            (8, Elem::Label) => i64::from_le_bytes(a) as f64,
            (4, _) => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            _ => f64::from_le_bytes(a),
        }
    };
    let w = match e {
        Elem::Label => arch.label_bytes,
        _ => arch.scalar_bytes,
    };
    let flat: Vec<f64> = bytes.chunks_exact(w).map(word).collect();
    match e {
        Elem::Label | Elem::Scalar => Value::Scalars(flat),
        Elem::Tuple(3) => Value::Vectors(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()),
        Elem::Tuple(k) => Value::List(flat.chunks_exact(k).map(|c| Value::Scalars(c.to_vec())).collect()),
    }
}
