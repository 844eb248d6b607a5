//! One instant of a log as the analysis sees it: the particles frame of a step and, when the
//! contacts channel was on, its contacts frame, with each contact resolved to particle rows.
//! Built from the logged Arrow batches or by hand (the known-answer tests do).

use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, UInt16Array, UInt32Array, UInt64Array};

use crate::engine::math::{Mat2, Vec2, THICKNESS_M};

/// A contact of the snapshot: body `i` is a particle row, `j` another row or `None` for a wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactRow {
    pub i: usize,
    pub j: Option<usize>,
    pub wall_group: Option<u16>,
    pub normal_n: f64,
    /// On body j along t = (−n_y, n_x).
    pub tangential_n: f64,
    /// Unit normal from i to j (or the wall).
    pub normal: Vec2,
    pub point_m: Vec2,
}

impl ContactRow {
    /// Force on body j (the wall for a wall contact); body i feels the opposite.
    pub fn force_on_j(&self) -> Vec2 {
        self.normal * self.normal_n + self.normal.perp() * self.tangential_n
    }
}

/// One contact seen from one of its particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    pub contact: usize,
    /// Unit vector from this particle's centre towards the contact.
    pub direction: Vec2,
    pub normal_n: f64,
    pub tangential_n: f64,
    pub other: Option<usize>,
    pub wall_group: Option<u16>,
    /// Force on this particle.
    pub force: Vec2,
}

#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    pub step: u64,
    pub sim_time_s: f64,
    pub shear_strain: Option<f64>,
    pub id: Vec<u64>,
    pub generation: Vec<u32>,
    pub x_m: Vec<Vec2>,
    pub radius_m: Vec<f64>,
    pub mass_kg: Vec<f64>,
    pub parent_id: Vec<Option<u64>>,
    pub v_m_s: Vec<Vec2>,
    pub omega_rad_s: Vec<f64>,
    /// `None` when the contacts channel had no frame at this step.
    pub contacts: Option<Vec<ContactRow>>,
    start: Vec<usize>,
    touches: Vec<(usize, bool)>,
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> Result<&'a T, String> {
    b.column_by_name(name)
        .ok_or_else(|| format!("column `{name}` missing"))?
        .as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| format!("column `{name}` has an unexpected type"))
}

impl Snapshot {
    /// A snapshot of hand-made particles (id, generation, centre, radius, mass) and contacts.
    pub fn new(step: u64, particles: Vec<(u64, u32, Vec2, f64, f64)>, contacts: Option<Vec<ContactRow>>) -> Snapshot {
        let mut s = Snapshot { step, contacts, ..Default::default() };
        for (id, g, x, r, m) in particles {
            s.id.push(id);
            s.generation.push(g);
            s.x_m.push(x);
            s.radius_m.push(r);
            s.mass_kg.push(m);
            s.parent_id.push(None);
            s.v_m_s.push(Vec2::ZERO);
            s.omega_rad_s.push(0.0);
        }
        s.index();
        s
    }

    /// From a logged particles frame and, optionally, the contacts frame of the same step.
    /// Contacts naming a particle the frame lacks are an error (the log is inconsistent).
    pub fn from_batches(particles: &RecordBatch, contacts: Option<&RecordBatch>) -> Result<Snapshot, String> {
        let ids = column::<UInt64Array>(particles, "id")?;
        let step = column::<UInt64Array>(particles, "step")?;
        let time = column::<Float64Array>(particles, "sim_time_s")?;
        let gen = column::<UInt32Array>(particles, "generation")?;
        let (x, y) = (column::<Float64Array>(particles, "x_m")?, column::<Float64Array>(particles, "y_m")?);
        let r = column::<Float64Array>(particles, "radius_m")?;
        let m = column::<Float64Array>(particles, "mass_kg")?;
        let parent = column::<UInt64Array>(particles, "parent_id")?;
        let (vx, vy) = (column::<Float64Array>(particles, "vx_m_s")?, column::<Float64Array>(particles, "vy_m_s")?);
        let omega = column::<Float64Array>(particles, "omega_rad_s")?;
        let n = ids.len();
        let mut s = Snapshot {
            step: if n > 0 { step.value(0) } else { 0 },
            sim_time_s: if n > 0 { time.value(0) } else { 0.0 },
            id: ids.values().to_vec(),
            generation: gen.values().to_vec(),
            x_m: (0..n).map(|k| Vec2::new(x.value(k), y.value(k))).collect(),
            radius_m: r.values().to_vec(),
            mass_kg: m.values().to_vec(),
            parent_id: (0..n).map(|k| (!parent.is_null(k)).then(|| parent.value(k))).collect(),
            v_m_s: (0..n).map(|k| Vec2::new(vx.value(k), vy.value(k))).collect(),
            omega_rad_s: omega.values().to_vec(),
            ..Default::default()
        };
        if let Some(c) = contacts {
            let row_of: std::collections::HashMap<u64, usize> = s.id.iter().enumerate().map(|(k, &i)| (i, k)).collect();
            let find = |id: u64| {
                row_of.get(&id).copied().ok_or_else(|| format!("contact names particle {id}, not in the frame"))
            };
            let (ii, jj) = (column::<UInt64Array>(c, "id_i")?, column::<UInt64Array>(c, "id_j")?);
            let wall = column::<BooleanArray>(c, "is_wall")?;
            let group = column::<UInt16Array>(c, "wall_group")?;
            let (fnn, ftn) =
                (column::<Float64Array>(c, "normal_force_n")?, column::<Float64Array>(c, "tangential_force_n")?);
            let (nx, ny) = (column::<Float64Array>(c, "nx")?, column::<Float64Array>(c, "ny")?);
            let (px, py) = (column::<Float64Array>(c, "contact_x_m")?, column::<Float64Array>(c, "contact_y_m")?);
            let mut rows = Vec::with_capacity(c.num_rows());
            for k in 0..c.num_rows() {
                let is_wall = wall.value(k);
                rows.push(ContactRow {
                    i: find(ii.value(k))?,
                    j: if is_wall || jj.is_null(k) { None } else { Some(find(jj.value(k))?) },
                    wall_group: (is_wall && !group.is_null(k)).then(|| group.value(k)),
                    normal_n: fnn.value(k),
                    tangential_n: ftn.value(k),
                    normal: Vec2::new(nx.value(k), ny.value(k)),
                    point_m: Vec2::new(px.value(k), py.value(k)),
                });
            }
            s.contacts = Some(rows);
        }
        s.index();
        Ok(s)
    }

    /// The per-particle index of the contacts, in contact-row order (the engine's order, so
    /// sums over a particle's contacts repeat its own to the bit).
    fn index(&mut self) {
        let n = self.id.len();
        let rows = self.contacts.as_deref().unwrap_or(&[]);
        let mut count = vec![0usize; n + 1];
        for c in rows {
            count[c.i + 1] += 1;
            if let Some(j) = c.j {
                count[j + 1] += 1;
            }
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut touches = vec![(0, false); count[n]];
        for (k, c) in rows.iter().enumerate() {
            touches[fill[c.i]] = (k, false);
            fill[c.i] += 1;
            if let Some(j) = c.j {
                touches[fill[j]] = (k, true);
                fill[j] += 1;
            }
        }
        self.start = count;
        self.touches = touches;
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub fn has_contacts(&self) -> bool {
        self.contacts.is_some()
    }

    pub fn diameters_m(&self) -> Vec<f64> {
        self.radius_m.iter().map(|r| 2.0 * r).collect()
    }

    /// The contacts of particle row `p`, seen from it.
    pub fn touches(&self, p: usize) -> impl Iterator<Item = Touch> + '_ {
        let rows = self.contacts.as_deref().unwrap_or(&[]);
        let range = match (self.start.get(p), self.start.get(p + 1)) {
            (Some(&a), Some(&b)) => a..b,
            _ => 0..0,
        };
        self.touches[range].iter().map(move |&(k, as_j)| {
            let c = &rows[k];
            let f = c.force_on_j();
            if as_j {
                Touch {
                    contact: k,
                    direction: -c.normal,
                    normal_n: c.normal_n,
                    tangential_n: c.tangential_n,
                    other: Some(c.i),
                    wall_group: None,
                    force: f,
                }
            } else {
                Touch {
                    contact: k,
                    direction: c.normal,
                    normal_n: c.normal_n,
                    tangential_n: c.tangential_n,
                    other: c.j,
                    wall_group: c.wall_group,
                    force: -f,
                }
            }
        })
    }

    pub fn contact_count(&self, p: usize) -> usize {
        self.start.get(p + 1).zip(self.start.get(p)).map(|(b, a)| b - a).unwrap_or(0)
    }

    /// Love's average stress of particle `p`, compression positive:
    /// σ = −(1 / (π r² t)) Σ_c (x_c − x_p) ⊗ F_c, F_c the contact force on p.
    pub fn particle_stress_pa(&self, p: usize) -> Mat2 {
        let rows = self.contacts.as_deref().unwrap_or(&[]);
        let mut s = Mat2::default();
        for t in self.touches(p) {
            s += Mat2::outer(rows[t.contact].point_m - self.x_m[p], t.force);
        }
        let v = std::f64::consts::PI * self.radius_m[p] * self.radius_m[p] * THICKNESS_M;
        s.scale(-1.0 / v)
    }
}

/// What a log holds for the analysis, in log order.
pub enum Replayed {
    /// The run record (`crushdem.run`).
    Run(std::collections::BTreeMap<String, String>),
    /// A particles frame, with the contacts frame of its step when logged and the macro γ of
    /// its step when there is one.
    Snapshot(Box<Snapshot>),
    Breakage(Box<crate::engine::events::BreakageEvent>),
}

type Pending = (u64, RecordBatch, Option<RecordBatch>);

/// A log streamed as `Replayed` items: the frames of one step are gathered before its snapshot
/// comes out, so memory is one step's frames. A decoding error or an inconsistent frame ends the
/// stream; it is kept in `error` and everything before it has come out.
pub struct Replay {
    reader: Box<dyn crate::io::replay::LogReader>,
    pending: Option<Pending>,
    gamma: Option<(u64, f64)>,
    out: std::collections::VecDeque<Replayed>,
    done: bool,
    pub error: Option<String>,
}

impl Replay {
    pub fn open(log: &std::path::Path) -> Result<Replay, crate::io::replay::ReplayError> {
        Ok(Replay {
            reader: crate::io::replay::open(log)?,
            pending: None,
            gamma: None,
            out: Default::default(),
            done: false,
            error: None,
        })
    }

    pub fn ending(&self) -> crate::io::replay::Ending {
        self.reader.ending()
    }

    fn flush(&mut self) {
        let Some((step, p, c)) = self.pending.take() else { return };
        match Snapshot::from_batches(&p, c.as_ref()) {
            Ok(mut s) => {
                s.shear_strain = self.gamma.filter(|g| g.0 == step).map(|g| g.1);
                self.out.push_back(Replayed::Snapshot(Box::new(s)));
            }
            Err(e) => {
                self.error = Some(format!("frame at step {step}: {e}"));
                self.done = true;
            }
        }
    }
}

impl Iterator for Replay {
    type Item = Result<Replayed, crate::io::replay::ReplayError>;

    fn next(&mut self) -> Option<Self::Item> {
        use crate::io::replay::{Entry, Frame, ReplayError};
        loop {
            if let Some(x) = self.out.pop_front() {
                return Some(Ok(x));
            }
            if self.done {
                return None;
            }
            match self.reader.next() {
                None => {
                    self.flush();
                    self.done = true;
                }
                Some(Err(e @ ReplayError::Decode { .. })) => {
                    self.error = Some(e.to_string());
                    self.flush();
                    self.done = true;
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Some(Ok(Entry::Metadata { name, values })) => {
                    if name == crate::io::format::META_RUN {
                        self.out.push_back(Replayed::Run(values));
                    }
                }
                Some(Ok(Entry::Frame { step, frame, .. })) => {
                    if self.pending.as_ref().is_some_and(|p| p.0 != step) {
                        self.flush();
                    }
                    match frame {
                        Frame::Particles(b) => self.pending = Some((step, b, None)),
                        Frame::Contacts(b) => {
                            if let Some(p) = self.pending.as_mut().filter(|p| p.0 == step) {
                                p.2 = Some(b);
                            }
                        }
                        Frame::Macro(m) => {
                            if let Some(g) = m.shear_strain {
                                self.gamma = Some((step, g));
                            }
                        }
                        Frame::Breakage(e) => self.out.push_back(Replayed::Breakage(e)),
                        Frame::Walls(_) | Frame::Stage(_) => {}
                    }
                }
                Some(Ok(_)) => {}
            }
        }
    }
}
