//! The run-time check of the stages' declarations (debug builds, and so `cargo
//! test`): the chain check before a run trusts `reads()` and `writes()`; this module
//! verifies them on every stage as it runs.
//!
//! - **Writes**, on every one of the first 64 steps and every 16th after (and on
//!   the steps whose reads are audited): each column the stage does not declare in `writes()`
//!   must hold the same bits afterwards on every row that existed before (rows the
//!   stage appends carry a new particle's values and are not compared). A stage that
//!   adds particles (`capacity()` > 0) may also remove some: its rows are matched by
//!   id against a copy of the table; for the others a digest of each column is
//!   compared, and adding or removing particles is itself an undeclared change.
//! - **Reads**, on steps 1, 2, 4, 8, …: the stage runs a second time from the same
//!   table and state, with a fresh scratch, on a table whose columns outside
//!   `reads()` ∪ `writes()` are perturbed (values nudged, NaN made finite, kinds and
//!   materials rotated). A stage that reads only what it declares gives the same
//!   bits in its written columns and its state; any difference, error or panic is a
//!   read it did not declare. The fresh scratch checks on the way that the results
//!   do not depend on the scratch.

use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::stage::{DynStage, Field, StageState, StepContext, COLUMN_FIELDS};
use crate::table::{Kind, ParticleTable};

/// The float columns of a field (none for `kind`, `material` and `air_sites`), with
/// their stride per row.
fn float_columns(t: &ParticleTable, f: Field) -> Vec<(&[f64], usize)> {
    let d = t.dim;
    match f {
        Field::Position => vec![(&t.position, d)],
        Field::Velocity => vec![(&t.velocity, d)],
        Field::Pressure => vec![(&t.pressure, 1)],
        Field::Mass => vec![(&t.mass, 1)],
        Field::Enthalpy => vec![(&t.enthalpy, 1)],
        Field::Temperature => vec![(&t.temperature, 1)],
        Field::SolidFraction => vec![(&t.solid_fraction, 1)],
        Field::Density => vec![(&t.density, 1)],
        Field::R0 => vec![(&t.r0, 1)],
        Field::FreezeRecord => vec![
            (&t.freeze_time, 1),
            (&t.freeze_gradient, 1),
            (&t.freeze_cooling_rate, 1),
        ],
        Field::EnthalpyRate => vec![(&t.enthalpy_rate, 1)],
        Field::Kind | Field::Material | Field::AirSites => vec![],
    }
}

fn float_columns_mut(t: &mut ParticleTable, f: Field) -> Vec<&mut Vec<f64>> {
    match f {
        Field::Position => vec![&mut t.position],
        Field::Velocity => vec![&mut t.velocity],
        Field::Pressure => vec![&mut t.pressure],
        Field::Mass => vec![&mut t.mass],
        Field::Enthalpy => vec![&mut t.enthalpy],
        Field::Temperature => vec![&mut t.temperature],
        Field::SolidFraction => vec![&mut t.solid_fraction],
        Field::Density => vec![&mut t.density],
        Field::R0 => vec![&mut t.r0],
        Field::FreezeRecord => vec![
            &mut t.freeze_time,
            &mut t.freeze_gradient,
            &mut t.freeze_cooling_rate,
        ],
        Field::EnthalpyRate => vec![&mut t.enthalpy_rate],
        Field::Kind | Field::Material | Field::AirSites => vec![],
    }
}

/// Pairs (row in `a`, row in `b`) of the particles both tables hold, by id (rows keep
/// their order when particles are appended or removed).
fn common_rows(a: &ParticleTable, b: &ParticleTable) -> Vec<(usize, usize)> {
    if a.id == b.id {
        return (0..a.len()).map(|i| (i, i)).collect();
    }
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        match a.id[i].cmp(&b.id[j]) {
            std::cmp::Ordering::Equal => {
                out.push((i, j));
                i += 1;
                j += 1;
            }
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
        }
    }
    out
}

/// Whether field `f` holds the same bits in `a` and `b` on the `rows` pairs.
fn same(f: Field, a: &ParticleTable, b: &ParticleTable, rows: &[(usize, usize)]) -> bool {
    match f {
        Field::Kind => rows.iter().all(|&(i, j)| a.kind[i] == b.kind[j]),
        Field::Material => rows.iter().all(|&(i, j)| a.material[i] == b.material[j]),
        _ => float_columns(a, f)
            .into_iter()
            .zip(float_columns(b, f))
            .all(|((ca, s), (cb, _))| {
                rows.iter().all(|&(i, j)| {
                    (0..s).all(|k| ca[i * s + k].to_bits() == cb[j * s + k].to_bits())
                })
            }),
    }
}

/// Changes every column outside `keep` so that a stage reading it computes
/// something else: floats nudged by a part in 10⁷ (NaN, the "not yet" of the
/// freezing record, becomes 0.5), kinds and materials rotated.
fn perturb(t: &mut ParticleTable, keep: &[Field], materials: usize) {
    for &f in COLUMN_FIELDS.iter().filter(|f| !keep.contains(f)) {
        match f {
            Field::Kind => t.kind.iter_mut().for_each(|k| {
                *k = Kind::ALL[(*k as usize + 1) % Kind::ALL.len()];
            }),
            Field::Material => t
                .material
                .iter_mut()
                .for_each(|m| *m = ((*m as usize + 1) % materials.max(1)) as u8),
            _ => {
                for c in float_columns_mut(t, f) {
                    c.iter_mut().for_each(|x| {
                        *x = if x.is_nan() {
                            0.5
                        } else {
                            *x * (1.0 + 1e-7) + 1e-9
                        }
                    });
                }
            }
        }
    }
}

/// Steps on which the reads are audited: 1, 2, 4, 8, … (a second run of the stage
/// costs a step; a run of N steps pays for log₂ N of them).
fn audit_reads_at(step: u64) -> bool {
    step.is_power_of_two()
}

/// Steps on which a stage is audited at all: every one of the first 64 (where a
/// chain starts, pours its first layers and makes its first contacts), every 16th
/// after, and those of the reads. A stage's undeclared write recurs (it is in its
/// code path for a kind of event: freezing, emitting, venting), so a sample of the
/// steps finds it; the audit then costs the tests a few per cent, not a tenth.
pub(crate) fn audited(step: u64) -> bool {
    step <= 64 || step.is_multiple_of(16) || audit_reads_at(step)
}

/// A digest of a column: the wrapping sum of its words, each XORed with a multiple
/// of its index by an odd constant, so that a changed value, or two values swapped,
/// change it (short of a change made to cancel). It vectorises: an audited stage
/// costs a few passes over the table.
fn digest(col: impl Iterator<Item = u64>) -> u64 {
    const ODD: u64 = 0x9e37_79b9_7f4a_7c15;
    col.enumerate().fold(0u64, |acc, (k, x)| {
        acc.wrapping_add(x ^ (k as u64).wrapping_mul(ODD))
    })
}

fn column_digests(t: &ParticleTable, fields: &[Field], rows: usize) -> Vec<u64> {
    fields
        .iter()
        .map(|&f| match f {
            Field::Kind => digest(t.kind[..rows].iter().map(|&k| k as u64)),
            Field::Material => digest(t.material[..rows].iter().map(|&m| m as u64)),
            _ => float_columns(t, f)
                .into_iter()
                .map(|(c, s)| digest(c[..rows * s].iter().map(|x| x.to_bits())))
                .fold(0u64, |a, h| a.rotate_left(7) ^ h),
        })
        .collect()
}

/// What the audit keeps of a stage's input: the digests of the columns it must not
/// change, and, where it needs them, a copy of the table and the stage's state.
#[derive(Default)]
pub(crate) struct Before {
    ids: Vec<u32>,
    kept: Vec<Field>,
    digests: Vec<u64>,
    /// The input, kept on the steps whose reads are audited and for stages that
    /// add particles (matched by id).
    copy: Option<(ParticleTable, StageState)>,
    /// On a step the stage declares itself idle on (`idle_on`): the digest of every
    /// column, the row count and the encoded state, none of which may change.
    idle: Option<(Vec<u64>, usize, Vec<u8>)>,
}

impl Before {
    /// Takes what the audit of `st`'s run from `table` and `state` needs.
    pub(crate) fn take(
        &mut self,
        st: &dyn DynStage,
        table: &ParticleTable,
        state: &StageState,
        ctx: &StepContext,
    ) {
        self.ids.clone_from(&table.id);
        self.kept = COLUMN_FIELDS
            .iter()
            .filter(|f| !st.writes().contains(f))
            .copied()
            .collect();
        self.digests = column_digests(table, &self.kept, table.len());
        self.copy = (audit_reads_at(ctx.step) || st.capacity() > 0)
            .then(|| (table.clone(), st.clone_state(state)));
        self.idle = st.idle_on(ctx.step).then(|| {
            (
                column_digests(table, COLUMN_FIELDS, table.len()),
                table.len(),
                st.encode_state(state),
            )
        });
    }
}

/// Audits one stage's run: `before` is what [`Before::take`] kept of its input,
/// `after` what it left. Returns what it did that it does not declare.
pub(crate) fn stage(
    st: &dyn DynStage,
    before: &Before,
    after: (&ParticleTable, &StageState),
    ctx: &StepContext,
) -> Result<(), String> {
    if let Some((digests, rows, state)) = &before.idle {
        let same = after.0.len() == *rows
            && column_digests(after.0, COLUMN_FIELDS, *rows) == *digests
            && st.encode_state(after.1) == *state;
        if !same {
            return Err(format!(
                "declares itself idle on step {} (idle_on), but changed the table or its state (audit of the declarations)",
                ctx.step
            ));
        }
    }
    let changed: Vec<&str> = match &before.copy {
        Some((table, _)) => {
            let rows = common_rows(table, after.0);
            before
                .kept
                .iter()
                .filter(|f| !same(**f, table, after.0, &rows))
                .map(|f| f.name())
                .collect()
        }
        None => {
            let n = before.ids.len();
            if after.0.len() < n || after.0.id[..n] != before.ids[..] {
                return Err(
                    "added or removed particles, but declares no capacity() for them (audit of the declarations)"
                        .into(),
                );
            }
            let now = column_digests(after.0, &before.kept, n);
            before
                .kept
                .iter()
                .zip(now.iter().zip(&before.digests))
                .filter(|(_, (a, b))| a != b)
                .map(|(f, _)| f.name())
                .collect()
        }
    };
    if !changed.is_empty() {
        return Err(format!(
            "changed `{}`, which it does not declare in writes() (audit of the declarations)",
            changed.join("`, `")
        ));
    }
    if !audit_reads_at(ctx.step) {
        return Ok(());
    }
    let Some((table0, state0)) = &before.copy else {
        return Ok(());
    };
    let keep: Vec<Field> = st.reads().iter().chain(st.writes()).copied().collect();
    let mut table = table0.clone();
    perturb(&mut table, &keep, ctx.materials.list.len());
    let mut state = st.clone_state(state0);
    let mut scratch = st.new_scratch();
    let run = catch_unwind(AssertUnwindSafe(|| {
        st.apply(&mut table, &mut state, &mut scratch, ctx)
    }));
    let undeclared = COLUMN_FIELDS
        .iter()
        .filter(|f| !keep.contains(f))
        .map(|f| f.name())
        .collect::<Vec<_>>()
        .join("`, `");
    let why = match run {
        Err(_) => Some("panicked".to_string()),
        Ok(Err(e)) => Some(format!("failed ({})", e.message)),
        Ok(Ok(())) if table.id != after.0.id => Some("kept other particles".to_string()),
        Ok(Ok(())) => {
            let rows = common_rows(&table, after.0);
            let differ: Vec<&str> = st
                .writes()
                .iter()
                .filter(|f| !same(**f, &table, after.0, &rows))
                .map(|f| f.name())
                .collect();
            if !differ.is_empty() {
                Some(format!("wrote other `{}`", differ.join("`, `")))
            } else if st.encode_state(&state) != st.encode_state(after.1) {
                Some("left another state".to_string())
            } else {
                None
            }
        }
    };
    match why {
        None => Ok(()),
        Some(why) => Err(format!(
            "run again from the same input, with a fresh scratch and the columns it does not declare in reads() or writes() (`{undeclared}`) changed, it {why}: it reads an undeclared column, or its results depend on its scratch (audit of the declarations)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::Particle;

    fn table() -> ParticleTable {
        let mut t = ParticleTable::new(2);
        for i in 0..3 {
            t.push(Particle {
                kind: Kind::Liquid,
                material: 0,
                position: vec![i as f64, 0.0],
                velocity: vec![0.0, 0.0],
                mass: 1.0,
                enthalpy: 1.0,
                temperature: 1.0,
                solid_fraction: 0.0,
                density: 1.0,
                r0: 1.0,
            });
        }
        t
    }

    #[test]
    fn rows_match_by_id_across_removal_and_append() {
        let a = table();
        let mut b = a.clone();
        b.retain(&[true, false, true]);
        let p = Particle {
            kind: Kind::Air,
            material: 0,
            position: vec![9.0, 9.0],
            velocity: vec![0.0, 0.0],
            mass: 2.0,
            enthalpy: 2.0,
            temperature: 2.0,
            solid_fraction: 0.0,
            density: 2.0,
            r0: 1.0,
        };
        b.push(p);
        assert_eq!(common_rows(&a, &b), vec![(0, 0), (2, 1)]);
        assert!(COLUMN_FIELDS
            .iter()
            .all(|f| same(*f, &a, &b, &common_rows(&a, &b))));
        b.mass[1] = 3.0;
        assert!(!same(Field::Mass, &a, &b, &common_rows(&a, &b)));
    }

    #[test]
    fn perturbation_changes_every_column_outside_the_kept_ones() {
        let a = table();
        let mut b = a.clone();
        perturb(&mut b, &[Field::Position], 2);
        let rows = common_rows(&a, &b);
        for f in COLUMN_FIELDS {
            assert_eq!(
                same(*f, &a, &b, &rows),
                *f == Field::Position,
                "{}",
                f.name()
            );
        }
    }
}
