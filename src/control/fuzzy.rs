//! A small general fuzzy inference engine: singleton fuzzifier, trapezoid/triangle input
//! sets, product inference over a rule table, centre-average defuzzifier
//! (Mahmoodabadi & Ziaei 2019, §3, items I–III):
//!
//! y(x) = Σ_k w_k y_k / Σ_k w_k,  w_k = Π_i μ_{A_ki}(x_i),
//!
//! where rule k reads "IF x_1 is A_k1 AND … THEN y is y_k" (y_k = centre of its output
//! set). Evaluation allocates nothing; construction validates the configuration.

use serde::{Deserialize, Serialize};

/// Maximum number of inputs one system takes (rule antecedents are fixed-size arrays).
pub const MAX_INPUTS: usize = 4;

/// A membership function over one input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum MembershipFn {
    /// 0 at `left`, 1 at `peak`, 0 at `right`, linear in between, 0 outside.
    Triangle { left: f64, peak: f64, right: f64 },
    /// 0 up to `a`, rising to 1 at `b`, 1 up to `c`, falling to 0 at `d`.
    /// `a = b = -inf` (or `c = d = +inf`) make a shoulder, full out to infinity.
    Trapezoid { a: f64, b: f64, c: f64, d: f64 },
}

impl MembershipFn {
    /// Degree of membership μ(x) ∈ [0, 1].
    #[inline]
    pub fn degree(&self, x: f64) -> f64 {
        match *self {
            MembershipFn::Triangle { left, peak, right } => {
                if x <= left || x >= right {
                    if x == peak {
                        1.0
                    } else {
                        0.0
                    }
                } else if x <= peak {
                    (x - left) / (peak - left)
                } else {
                    (right - x) / (right - peak)
                }
            }
            MembershipFn::Trapezoid { a, b, c, d } => {
                if x < a || x > d {
                    0.0
                } else if x >= b && x <= c {
                    1.0
                } else if x < b {
                    (x - a) / (b - a)
                } else {
                    (d - x) / (d - c)
                }
            }
        }
    }

    fn validate(&self) -> Result<(), String> {
        match *self {
            MembershipFn::Triangle { left, peak, right } => {
                if !(left.is_finite() && peak.is_finite() && right.is_finite()) {
                    return Err("triangle corners must be finite".into());
                }
                if !(left < peak && peak < right) {
                    return Err(format!(
                        "triangle needs left < peak < right, got {left}, {peak}, {right}"
                    ));
                }
            }
            MembershipFn::Trapezoid { a, b, c, d } => {
                if [a, b, c, d].iter().any(|v| v.is_nan()) {
                    return Err("trapezoid corners must not be NaN".into());
                }
                if !(a <= b && b <= c && c <= d) {
                    return Err(format!("trapezoid needs a <= b <= c <= d, got {a}, {b}, {c}, {d}"));
                }
                if (a.is_infinite() && b != a) || (d.is_infinite() && c != d) {
                    return Err("an infinite corner makes a shoulder: use a = b = -inf or c = d = +inf".into());
                }
                if (b.is_infinite() && b > 0.0) || (c.is_infinite() && c < 0.0) {
                    return Err("trapezoid core [b, c] is empty".into());
                }
            }
        }
        Ok(())
    }
}

/// A named input set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FuzzySet {
    pub name: String,
    #[serde(flatten)]
    pub membership: MembershipFn,
}

/// One rule: for each input the index of its set (`None` = "any", μ = 1), and the
/// singleton output y_k.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    pub antecedent: [Option<u8>; MAX_INPUTS],
    pub output: f64,
}

/// Why a fuzzy system was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FuzzyError {
    #[error("fuzzy system needs 1..={MAX_INPUTS} inputs, got {0}")]
    InputCount(usize),
    #[error("input {input} set `{set}`: {problem}")]
    BadSet { input: usize, set: String, problem: String },
    #[error("input {0} has no sets")]
    NoSets(usize),
    #[error("rule {rule}: {problem}")]
    BadRule { rule: usize, problem: String },
    #[error("no rules")]
    NoRules,
}

/// A multi-input single-output fuzzy system.
#[derive(Clone, Debug, PartialEq)]
pub struct FuzzySystem {
    inputs: Vec<Vec<FuzzySet>>,
    rules: Vec<Rule>,
    /// Output when no rule fires (Σ w_k = 0).
    default_output: f64,
}

impl FuzzySystem {
    /// Build and validate a system from its input sets and rule table.
    pub fn new(inputs: Vec<Vec<FuzzySet>>, rules: Vec<Rule>, default_output: f64) -> Result<Self, FuzzyError> {
        if inputs.is_empty() || inputs.len() > MAX_INPUTS {
            return Err(FuzzyError::InputCount(inputs.len()));
        }
        for (i, sets) in inputs.iter().enumerate() {
            if sets.is_empty() {
                return Err(FuzzyError::NoSets(i));
            }
            for s in sets {
                s.membership.validate().map_err(|problem| FuzzyError::BadSet {
                    input: i,
                    set: s.name.clone(),
                    problem,
                })?;
            }
        }
        if rules.is_empty() {
            return Err(FuzzyError::NoRules);
        }
        for (k, r) in rules.iter().enumerate() {
            if !r.output.is_finite() {
                return Err(FuzzyError::BadRule {
                    rule: k,
                    problem: "output must be finite".into(),
                });
            }
            for (i, a) in r.antecedent.iter().enumerate() {
                if let Some(set) = a {
                    if i >= inputs.len() {
                        return Err(FuzzyError::BadRule {
                            rule: k,
                            problem: format!("names input {i}, but the system has {} inputs", inputs.len()),
                        });
                    }
                    if *set as usize >= inputs[i].len() {
                        return Err(FuzzyError::BadRule {
                            rule: k,
                            problem: format!("input {i} has no set number {set}"),
                        });
                    }
                }
            }
        }
        if !default_output.is_finite() {
            return Err(FuzzyError::BadRule {
                rule: usize::MAX,
                problem: "default output must be finite".into(),
            });
        }
        Ok(Self {
            inputs,
            rules,
            default_output,
        })
    }

    /// Number of inputs.
    pub fn input_count(&self) -> usize {
        self.inputs.len()
    }

    /// The input sets.
    pub fn inputs(&self) -> &[Vec<FuzzySet>] {
        &self.inputs
    }

    /// The rule table.
    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// Evaluate y(x) (centre average of the product-inferred rule strengths). Inputs
    /// beyond `input_count` are ignored; a non-finite input gives `default_output`.
    /// Allocates nothing.
    #[inline]
    pub fn evaluate(&self, x: &[f64]) -> f64 {
        let mut num = 0.0;
        let mut den = 0.0;
        for rule in &self.rules {
            let mut w = 1.0;
            for (i, sets) in self.inputs.iter().enumerate() {
                if let Some(set) = rule.antecedent[i] {
                    w *= sets[set as usize].membership.degree(x[i]);
                }
            }
            num += w * rule.output;
            den += w;
        }
        if den > 0.0 && num.is_finite() {
            num / den
        } else {
            self.default_output
        }
    }

    /// The paper's scheduler (Table 2): one input x = e / E with sets NL (trapezoid, full
    /// at x ≤ −1, zero at x ≥ 0), Z (triangle, peak 0, feet ±1), PL (mirror of NL); rules
    /// NL → `outer`, Z → `centre`, PL → `outer`. With the defaults (1, 0.5) this is
    /// ΔW = 1 − 0.5 μ_Z(x). `width` moves the breakpoints ±1 to ±width.
    pub fn paper_scheduler(width: f64, outer: f64, centre: f64) -> Result<Self, FuzzyError> {
        let inf = f64::INFINITY;
        let sets = vec![
            FuzzySet {
                name: "NL".into(),
                membership: MembershipFn::Trapezoid {
                    a: -inf,
                    b: -inf,
                    c: -width,
                    d: 0.0,
                },
            },
            FuzzySet {
                name: "Z".into(),
                membership: MembershipFn::Triangle {
                    left: -width,
                    peak: 0.0,
                    right: width,
                },
            },
            FuzzySet {
                name: "PL".into(),
                membership: MembershipFn::Trapezoid {
                    a: 0.0,
                    b: width,
                    c: inf,
                    d: inf,
                },
            },
        ];
        let rule = |set: u8, output: f64| Rule {
            antecedent: [Some(set), None, None, None],
            output,
        };
        Self::new(
            vec![sets],
            vec![rule(0, outer), rule(1, centre), rule(2, outer)],
            centre,
        )
    }

    /// Re-shape a system built by [`FuzzySystem::paper_scheduler`] in place (no
    /// allocation): new breakpoint `width` and rule outputs. Refused (nothing changes) if
    /// the values are invalid or the system does not have the paper's shape.
    pub fn reshape_paper_scheduler(&mut self, width: f64, outer: f64, centre: f64) -> Result<(), FuzzyError> {
        if self.inputs.len() != 1 || self.inputs[0].len() != 3 || self.rules.len() != 3 {
            return Err(FuzzyError::BadRule {
                rule: 0,
                problem: "not a paper-shaped scheduler".into(),
            });
        }
        let inf = f64::INFINITY;
        let sets = [
            MembershipFn::Trapezoid {
                a: -inf,
                b: -inf,
                c: -width,
                d: 0.0,
            },
            MembershipFn::Triangle {
                left: -width,
                peak: 0.0,
                right: width,
            },
            MembershipFn::Trapezoid {
                a: 0.0,
                b: width,
                c: inf,
                d: inf,
            },
        ];
        for (i, m) in sets.iter().enumerate() {
            m.validate().map_err(|problem| FuzzyError::BadSet {
                input: 0,
                set: self.inputs[0][i].name.clone(),
                problem,
            })?;
        }
        if !(outer.is_finite() && centre.is_finite()) {
            return Err(FuzzyError::BadRule {
                rule: 0,
                problem: "rule outputs must be finite".into(),
            });
        }
        for (i, m) in sets.into_iter().enumerate() {
            self.inputs[0][i].membership = m;
        }
        self.rules[0].output = outer;
        self.rules[1].output = centre;
        self.rules[2].output = outer;
        self.default_output = centre;
        Ok(())
    }
}
