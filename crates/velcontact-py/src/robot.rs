//! `velcontact.RobotModel`: a URDF model with kinematics, numpy in and out.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, RwLock};

use nalgebra::{Isometry3, Matrix3xX};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use velcontact_core::kinematics::{self as kin, Data, ReferenceFrame};
use velcontact_core::model::{CollisionShape, LinkId, LoadOptions, Model};

use crate::arrays::{AnyArray, point, pose, poses, rows, twist, twists, vector};
use crate::errors::{IntoPy, invalid};

/// A robot model read from URDF, with forward kinematics, body Jacobians
/// and link twists.
///
/// Twists are ``[v; w]`` (linear first). ``q`` and ``qd`` hold one entry per
/// movable, non-mimic joint in URDF document order (``joint_names``).
#[pyclass(module = "velcontact", frozen)]
pub struct RobotModel {
    model: RwLock<Arc<Model>>,
    data: Mutex<Data>,
}

fn frame_of(s: &str) -> PyResult<ReferenceFrame> {
    match s {
        "local" => Ok(ReferenceFrame::Local),
        "world" => Ok(ReferenceFrame::World),
        "local_world_aligned" => Ok(ReferenceFrame::LocalWorldAligned),
        other => Err(invalid(
            "frame",
            "'local', 'world' or 'local_world_aligned'",
            format!("'{other}'"),
        )),
    }
}

fn mat4<'py>(py: Python<'py>, h: &Isometry3<f64>) -> Bound<'py, PyArray2<f64>> {
    let m = h.to_homogeneous();
    let mut v = Vec::with_capacity(16);
    for r in 0..4 {
        for c in 0..4 {
            v.push(m[(r, c)]);
        }
    }
    PyArray1::from_vec(py, v)
        .reshape([4, 4])
        .expect("16 values reshape to (4, 4)")
}

impl RobotModel {
    /// RNEA for `bias_forces` (no `qdd`) and `rnea`.
    fn inverse_dynamics(
        &self,
        q: &AnyArray<'_>,
        qd: &AnyArray<'_>,
        qdd: Option<&AnyArray<'_>>,
        base_pose: Option<&AnyArray<'_>>,
        gravity: Option<&AnyArray<'_>>,
    ) -> PyResult<Vec<f64>> {
        use velcontact_core::dynamics as dy;
        let m = self.model();
        let n = dy::dim(&m);
        let q = vector("q", q, m.nq())?;
        let qd = vector("qd", qd, n)?;
        let qdd = match qdd {
            Some(a) => vector("qdd", a, n)?.into_owned(),
            None => vec![0.0; n],
        };
        let base = base_pose.map(|b| pose("base_pose", b)).transpose()?;
        let g = gravity
            .map(|g| crate::arrays::point("gravity", g))
            .transpose()?
            .unwrap_or(dy::GRAVITY);
        let mut d = dy::DynamicsData::new(&m);
        Ok(dy::rnea(&m, &mut d, &q, &qd, &qdd, base.as_ref(), &g)
            .py()?
            .to_vec())
    }

    fn new(model: Model) -> Self {
        let data = Data::new(&model);
        Self {
            model: RwLock::new(Arc::new(model)),
            data: Mutex::new(data),
        }
    }

    /// A snapshot of the model (cheap: an `Arc` clone).
    pub fn model(&self) -> Arc<Model> {
        self.model.read().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Runs `f` with the model and a workspace: the shared one when free, a
    /// fresh one when another thread holds it.
    fn with<T>(&self, f: impl FnOnce(&Model, &mut Data) -> PyResult<T>) -> PyResult<T> {
        let model = self.model();
        match self.data.try_lock() {
            Ok(mut d) => {
                if !d.is_for(&model) {
                    *d = Data::new(&model);
                }
                f(&model, &mut d)
            }
            Err(_) => f(&model, &mut Data::new(&model)),
        }
    }

    fn link(model: &Model, name: &str) -> PyResult<LinkId> {
        model.link_id(name).py()
    }
}

#[pymethods]
impl RobotModel {
    /// Loads a URDF file. ``package_dirs`` are searched for ``package://``
    /// meshes, then ``VELCONTACT_PACKAGE_PATH``, ``ROS_PACKAGE_PATH``,
    /// ``AMENT_PREFIX_PATH``'s ``share/`` folders and the package the URDF
    /// lies in; meshes are only read when geometry is used.
    #[staticmethod]
    #[pyo3(signature = (path, *, floating_base = false, package_dirs = Vec::new()))]
    fn from_urdf(
        py: Python<'_>,
        path: PathBuf,
        floating_base: bool,
        package_dirs: Vec<PathBuf>,
    ) -> PyResult<Self> {
        let opts = LoadOptions {
            floating_base,
            package_dirs,
            base_dir: None,
        };
        let model = py.detach(|| Model::from_urdf_file(&path, &opts)).py()?;
        Ok(Self::new(model))
    }

    /// Loads a URDF document from a string; relative mesh paths resolve
    /// against ``base_dir`` (default: the working directory).
    #[staticmethod]
    #[pyo3(signature = (xml, *, floating_base = false, base_dir = None, package_dirs = Vec::new()))]
    fn from_urdf_string(
        xml: &str,
        floating_base: bool,
        base_dir: Option<PathBuf>,
        package_dirs: Vec<PathBuf>,
    ) -> PyResult<Self> {
        let opts = LoadOptions {
            floating_base,
            package_dirs,
            base_dir,
        };
        Ok(Self::new(Model::from_urdf_str(xml, &opts).py()?))
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.model().name().to_string()
    }

    /// Whether the root is a free-flying base.
    #[getter]
    fn floating_base(&self) -> bool {
        self.model().is_floating_base()
    }

    /// Movable, non-mimic joints in ``q`` order (URDF document order).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model().joint_names().to_vec()
    }

    /// Link names in URDF document order.
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.model().link_names().map(str::to_string).collect()
    }

    /// Length of ``q``.
    #[getter]
    fn nq(&self) -> usize {
        self.model().nq()
    }

    /// Length of ``qd`` (equal to ``nq``: a continuous joint takes one angle).
    #[getter]
    fn nv(&self) -> usize {
        self.model().nv()
    }

    /// The root link's name.
    #[getter]
    fn root_link(&self) -> String {
        self.model().root_link().name.clone()
    }

    /// ``(nq, 2)`` position limits ``[lower, upper]``; ``inf`` where the URDF
    /// gives none.
    #[getter]
    fn position_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let l = self.model().position_limits();
        let v: Vec<f64> = l.iter().flat_map(|(a, b)| [*a, *b]).collect();
        PyArray1::from_vec(py, v)
            .reshape([l.len(), 2])
            .expect("2 values per joint")
    }

    /// Names of the passive joints solved by the loop closures.
    #[getter]
    fn passive_joints(&self) -> Vec<String> {
        let m = self.model();
        m.passive_joints()
            .iter()
            .map(|&i| m.joint_names()[i].clone())
            .collect()
    }

    /// ``(4, 4)`` world-from-link pose at ``q``. ``base_pose`` is ``(4, 4)``
    /// or ``(7,)`` ``[x, y, z, qx, qy, qz, qw]`` (default identity).
    #[pyo3(signature = (link, q, *, base_pose = None))]
    fn link_pose<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        base_pose: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let base = base_pose.map(|b| pose("base_pose", &b)).transpose()?;
        let h = self.with(|m, d| {
            let id = Self::link(m, link)?;
            let q = vector("q", &q, m.nq())?;
            kin::forward_kinematics(m, d, &q, base.as_ref()).py()?;
            Ok(d.link_pose(m, id))
        })?;
        Ok(mat4(py, &h))
    }

    /// ``(6, nv)`` Jacobian of ``link`` relative to the base, rows
    /// ``[linear; angular]``, in ``frame``: ``"local"`` (default) is the
    /// body Jacobian of eq. 1, Pinocchio's LOCAL; ``"world"`` the spatial
    /// Jacobian (the velocity of the body point at the world origin, world
    /// axes); ``"local_world_aligned"`` the link origin's velocity in world
    /// axes.
    #[pyo3(signature = (link, q, *, frame = "local"))]
    fn link_jacobian<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let frame = frame_of(frame)?;
        let (v, nv) = self.with(|m, d| {
            let id = Self::link(m, link)?;
            let q = vector("q", &q, m.nq())?;
            kin::forward_kinematics(m, d, &q, None).py()?;
            let j = kin::compute_link_jacobian(m, d, id, frame).py()?;
            // Column-major storage of the transpose is the row-major matrix.
            Ok((j.transpose().as_slice().to_vec(), m.nv()))
        })?;
        PyArray1::from_vec(py, v).reshape([6, nv])
    }

    /// The same as ``link_jacobian``, under its earlier name (whose
    /// ``"body"`` is only the default frame).
    #[pyo3(signature = (link, q, *, frame = "local"))]
    fn body_jacobian<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.link_jacobian(py, link, q, frame)
    }

    /// ``(3, nv)`` Jacobian of the velocity of ``point`` (link frame) fixed
    /// to ``link``: ``v + w x c``, in ``frame``: ``"local"`` (link axes) or
    /// ``"local_world_aligned"`` / ``"world"`` (world axes; for a point's
    /// velocity the two are the same vector). Without ``frame``,
    /// ``world_aligned`` chooses, as before.
    #[pyo3(signature = (link, point, q, *, world_aligned = false, frame = None))]
    fn point_jacobian<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        point: AnyArray<'py>,
        q: AnyArray<'py>,
        world_aligned: bool,
        frame: Option<&str>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let frame = match frame {
            Some(f) => frame_of(f)?,
            None => ReferenceFrame::from(world_aligned),
        };
        let c = crate::arrays::point("point", &point)?;
        let (v, nv) = self.with(|m, d| {
            let id = Self::link(m, link)?;
            let q = vector("q", &q, m.nq())?;
            kin::forward_kinematics(m, d, &q, None).py()?;
            let mut out = Matrix3xX::zeros(m.nv());
            kin::link_point_jacobian(m, d, id, &c, frame, &mut out).py()?;
            Ok((out.transpose().as_slice().to_vec(), m.nv()))
        })?;
        PyArray1::from_vec(py, v).reshape([3, nv])
    }

    /// ``(6,)`` body twist ``[v; w]`` of ``link`` relative to the world, in
    /// the link frame (eq. 5). ``base_twist`` is the base's body twist
    /// (floating-base models only).
    #[pyo3(signature = (link, q, qd, *, base_pose = None, base_twist = None))]
    fn link_twist<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        base_pose: Option<AnyArray<'py>>,
        base_twist: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let base = base_pose.map(|b| pose("base_pose", &b)).transpose()?;
        let bt = base_twist.map(|b| twist("base_twist", &b)).transpose()?;
        let t = self.with(|m, d| {
            let id = Self::link(m, link)?;
            let q = vector("q", &q, m.nq())?;
            let qd = vector("qd", &qd, m.nv())?;
            kin::link_twist(m, d, id, &q, &qd, base.as_ref(), bt.as_ref()).py()
        })?;
        Ok(PyArray1::from_slice(py, t.to_vector().as_slice()))
    }

    /// ``(T, 4, 4)`` link poses for ``q`` of shape ``(T, nq)``; optional
    /// ``base_poses`` ``(T, 4, 4)`` or ``(T, 7)``. Releases the GIL and runs
    /// on all cores.
    #[pyo3(signature = (link, q, *, base_poses = None))]
    fn link_poses<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        base_poses: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self.model();
        let id = Self::link(&m, link)?;
        let (t, qs) = rows("q", &q, m.nq())?;
        let bases = base_poses.map(|b| poses("base_poses", &b, t)).transpose()?;
        let out = py
            .detach(|| {
                let mut out = vec![0.0; 16 * t];
                kin::link_poses_batch(&m, id, &qs, bases.as_deref(), &mut out).map(|_| out)
            })
            .py()?;
        Ok(PyArray1::from_vec(py, out).reshape([t, 4, 4])?.into_any())
    }

    /// ``(T, 6, nv)`` Jacobians for ``q`` of shape ``(T, nq)`` (see
    /// ``link_jacobian``). Releases the GIL and runs on all cores.
    #[pyo3(signature = (link, q, *, frame = "local"))]
    fn link_jacobians<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let frame = frame_of(frame)?;
        let m = self.model();
        let id = Self::link(&m, link)?;
        let (t, qs) = rows("q", &q, m.nq())?;
        let nv = m.nv();
        let out = py
            .detach(|| {
                let mut out = vec![0.0; 6 * nv * t];
                kin::link_jacobians_batch(&m, id, &qs, frame, &mut out).map(|_| out)
            })
            .py()?;
        Ok(PyArray1::from_vec(py, out).reshape([t, 6, nv])?.into_any())
    }

    /// The same as ``link_jacobians``, under its earlier name.
    #[pyo3(signature = (link, q, *, frame = "local"))]
    fn body_jacobians<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.link_jacobians(py, link, q, frame)
    }

    /// ``(T, 6)`` link body twists for ``q``, ``qd`` of shape ``(T, nq)``,
    /// optional ``base_poses`` ``(T, 4, 4)``/``(T, 7)`` and ``base_twists``
    /// ``(T, 6)``. Releases the GIL and runs on all cores.
    #[pyo3(signature = (link, q, qd, *, base_poses = None, base_twists = None))]
    fn link_twists<'py>(
        &self,
        py: Python<'py>,
        link: &str,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        base_poses: Option<AnyArray<'py>>,
        base_twists: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self.model();
        let id = Self::link(&m, link)?;
        let (t, qs) = rows("q", &q, m.nq())?;
        let (tq, qds) = rows("qd", &qd, m.nv())?;
        if tq != t {
            return Err(crate::errors::shape(
                "qd",
                &format!("shape ({t}, {}) like q", m.nv()),
                format!("shape ({tq}, {})", m.nv()),
            ));
        }
        let bases = base_poses.map(|b| poses("base_poses", &b, t)).transpose()?;
        let bts = base_twists
            .map(|b| twists("base_twists", &b, t))
            .transpose()?;
        let out = py
            .detach(|| {
                let mut out = vec![0.0; 6 * t];
                kin::link_twists_batch(
                    &m,
                    id,
                    &qs,
                    &qds,
                    bases.as_deref(),
                    bts.as_deref(),
                    &mut out,
                )
                .map(|_| out)
            })
            .py()?;
        Ok(PyArray1::from_vec(py, out).reshape([t, 6])?.into_any())
    }

    /// Declares that ``point_a`` on ``link_a`` and ``point_b`` on ``link_b``
    /// (each in its link frame) coincide, and which joints the loop
    /// determines (``passive_joints``).
    fn add_loop_closure(
        &self,
        link_a: &str,
        point_a: AnyArray<'_>,
        link_b: &str,
        point_b: AnyArray<'_>,
        passive_joints: Vec<String>,
    ) -> PyResult<()> {
        let pa = point("point_a", &point_a)?;
        let pb = point("point_b", &point_b)?;
        let names: Vec<&str> = passive_joints.iter().map(String::as_str).collect();
        let mut guard = self.model.write().unwrap_or_else(|e| e.into_inner());
        let new = (**guard)
            .clone()
            .with_loop_closure(link_a, pa, link_b, pb, &names)
            .py()?;
        // A workspace in use by another thread is rebuilt by `with` when it
        // next sees the new shape; never wait for it with the GIL held.
        if let Ok(mut d) = self.data.try_lock() {
            *d = Data::new(&new);
        }
        *guard = Arc::new(new);
        Ok(())
    }

    /// Solves the passive joints of ``q`` so the loops close; their entries
    /// in ``q`` are the warm start. Returns the completed ``(nq,)`` ``q``.
    /// Raises ``ConvergenceError`` when the loop cannot close.
    #[pyo3(signature = (q, *, tol = 1e-10, max_iter = 50))]
    fn solve_loop<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        tol: f64,
        max_iter: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out = self.with(|m, d| {
            let mut q = vector("q", &q, m.nq())?.into_owned();
            kin::solve_loop_positions(m, d, &mut q, tol, max_iter).py()?;
            Ok(q)
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Fills the passive entries of ``qd`` so the loops stay closed at
    /// ``q`` (which must satisfy them). Returns the completed ``(nv,)`` ``qd``.
    fn solve_loop_velocities<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out = self.with(|m, d| {
            let q = vector("q", &q, m.nq())?;
            let mut qd = vector("qd", &qd, m.nv())?.into_owned();
            kin::solve_loop_velocities(m, d, &q, &mut qd).py()?;
            Ok(qd)
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// The collision elements of ``link``: dicts with ``type`` (``"box"``,
    /// ``"cylinder"``, ``"sphere"``, ``"capsule"``, ``"mesh"``), ``origin``
    /// ``(4, 4)`` in the link frame, and ``size`` / ``radius`` / ``length``
    /// / ``filename`` / ``scale`` as in the URDF.
    fn collisions<'py>(&self, py: Python<'py>, link: &str) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let m = self.model();
        let id = Self::link(&m, link)?;
        let mut out = Vec::new();
        for c in &m.link(id).collisions {
            let d = PyDict::new(py);
            d.set_item("name", c.name.clone())?;
            d.set_item("origin", mat4(py, &c.origin))?;
            match &c.shape {
                CollisionShape::Box { size } => {
                    d.set_item("type", "box")?;
                    d.set_item("size", PyArray1::from_slice(py, size.as_slice()))?;
                }
                CollisionShape::Cylinder { radius, length } => {
                    d.set_item("type", "cylinder")?;
                    d.set_item("radius", radius)?;
                    d.set_item("length", length)?;
                }
                CollisionShape::Capsule { radius, length } => {
                    d.set_item("type", "capsule")?;
                    d.set_item("radius", radius)?;
                    d.set_item("length", length)?;
                }
                CollisionShape::Sphere { radius } => {
                    d.set_item("type", "sphere")?;
                    d.set_item("radius", radius)?;
                }
                CollisionShape::Mesh { filename, scale } => {
                    d.set_item("type", "mesh")?;
                    d.set_item("filename", filename)?;
                    d.set_item("scale", PyArray1::from_slice(py, scale.as_slice()))?;
                }
            }
            out.push(d);
        }
        Ok(out)
    }

    /// The path of a collision mesh of ``link``; raises
    /// ``MeshNotFoundError`` (a ``FileNotFoundError``) naming every place
    /// searched.
    fn resolve_mesh(&self, link: &str, filename: &str) -> PyResult<PathBuf> {
        let m = self.model();
        Self::link(&m, link)?;
        m.resolve_mesh(link, filename).py()
    }

    /// A copy with each body's mass and inertia scaled by ``scales``
    /// (one per body, the root first, in joint order), for inertial-noise
    /// studies.
    fn with_scaled_inertia(&self, scales: AnyArray<'_>) -> PyResult<RobotModel> {
        let m = self.model();
        let s = vector("scales", &scales, m.num_bodies())?;
        Ok(RobotModel::new(m.with_scaled_inertia(&s).py()?))
    }

    /// Number of rigid bodies (the root and one per movable joint).
    #[getter]
    fn num_bodies(&self) -> usize {
        self.model().num_bodies()
    }

    /// ``(n, n)`` joint-space mass matrix ``M(q)`` (CRBA); ``n = nv``, or
    /// ``6 + nv`` for a floating base with the base's body twist first.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = self.model();
        let q = vector("q", &q, m.nq())?;
        let mut d = velcontact_core::dynamics::DynamicsData::new(&m);
        let mm = velcontact_core::dynamics::mass_matrix(&m, &mut d, &q).py()?;
        let n = mm.nrows();
        PyArray1::from_vec(py, mm.transpose().as_slice().to_vec()).reshape([n, n])
    }

    /// ``(n,)`` bias forces ``C(q, qd) qd + g(q)`` (RNEA with zero
    /// acceleration); ``qd`` has the base's body twist first for a floating
    /// base, whose ``base_pose`` sets gravity's direction. ``gravity`` is
    /// the world-frame gravity (default ``[0, 0, -9.81]``).
    #[pyo3(signature = (q, qd, *, base_pose = None, gravity = None))]
    fn bias_forces<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        base_pose: Option<AnyArray<'py>>,
        gravity: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tau = self.inverse_dynamics(&q, &qd, None, base_pose.as_ref(), gravity.as_ref())?;
        Ok(PyArray1::from_vec(py, tau))
    }

    /// ``(n,)`` inverse dynamics ``M(q) qdd + C(q, qd) qd + g(q)`` (RNEA).
    #[pyo3(signature = (q, qd, qdd, *, base_pose = None, gravity = None))]
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        qdd: AnyArray<'py>,
        base_pose: Option<AnyArray<'py>>,
        gravity: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tau =
            self.inverse_dynamics(&q, &qd, Some(&qdd), base_pose.as_ref(), gravity.as_ref())?;
        Ok(PyArray1::from_vec(py, tau))
    }

    fn __repr__(&self) -> String {
        let m = self.model();
        format!(
            "RobotModel(name='{}', nq={}, links={}, floating_base={})",
            m.name(),
            m.nq(),
            m.links().len(),
            if m.is_floating_base() {
                "True"
            } else {
                "False"
            }
        )
    }
}
