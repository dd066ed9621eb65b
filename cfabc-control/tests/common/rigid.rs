//! A rigid body on the four nominal linear suspensions, wheels fixed to
//! the ground, carrying the 40 % overload: the channel form of
//! equations.md section 5 with a known lumped disturbance. Lets the laws
//! be tested without the 7-DOF plant.

use cfabc_control::Measurements;

pub struct RigidBody {
    pub q: [f64; 3],
    pub v: [f64; 3],
    pub acc: [f64; 3],
    pub ratio: f64,
    pub lx: [f64; 4],
    pub ly: [f64; 4],
    pub ka: [f64; 4],
    pub ca: [f64; 4],
    pub inertia: [f64; 3],
}

impl RigidBody {
    pub fn paper() -> Self {
        Self {
            q: [0.0; 3],
            v: [0.0; 3],
            acc: [0.0; 3],
            ratio: 0.4,
            lx: [2.8, 2.8, -2.0, -2.0],
            ly: [-1.0, 1.0, -1.0, 1.0],
            ka: [4.5e5, 4.5e5, 6.0e5, 6.0e5],
            ca: [2.4e4, 2.4e4, 3.2e4, 3.2e4],
            inertia: [24000.0, 1.5e5, 2.4e4],
        }
    }

    fn accel(&self, q: [f64; 3], v: [f64; 3], force: &[f64; 4]) -> [f64; 3] {
        let mut gen = [0.0; 3];
        for i in 0..4 {
            let dy = q[0] - self.lx[i] * q[1] + self.ly[i] * q[2];
            let ddy = v[0] - self.lx[i] * v[1] + self.ly[i] * v[2];
            let f = force[i] - self.ka[i] * dy - self.ca[i] * ddy;
            gen[0] += f;
            gen[1] -= self.lx[i] * f;
            gen[2] += self.ly[i] * f;
        }
        gen[0] -= self.ratio * self.inertia[0] * 9.81;
        let mut a = [0.0; 3];
        for c in 0..3 {
            a[c] = gen[c] / ((1.0 + self.ratio) * self.inertia[c]);
        }
        a
    }

    /// RK4 over `h` with the forces held.
    pub fn step(&mut self, h: f64, force: &[f64; 4]) {
        let f = |q: [f64; 3], v: [f64; 3]| (v, self.accel(q, v, force));
        let add = |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
        let (k1q, k1v) = f(self.q, self.v);
        let (k2q, k2v) = f(add(self.q, k1q, h / 2.0), add(self.v, k1v, h / 2.0));
        let (k3q, k3v) = f(add(self.q, k2q, h / 2.0), add(self.v, k2v, h / 2.0));
        let (k4q, k4v) = f(add(self.q, k3q, h), add(self.v, k3v, h));
        for c in 0..3 {
            self.q[c] += h / 6.0 * (k1q[c] + 2.0 * k2q[c] + 2.0 * k3q[c] + k4q[c]);
            self.v[c] += h / 6.0 * (k1v[c] + 2.0 * k2v[c] + 2.0 * k3v[c] + k4v[c]);
        }
        self.acc = self.accel(self.q, self.v, force);
    }

    pub fn measurements(&self) -> Measurements {
        let mut deflection = [0.0; 4];
        for (i, d) in deflection.iter_mut().enumerate() {
            *d = self.q[0] - self.lx[i] * self.q[1] + self.ly[i] * self.q[2];
        }
        Measurements {
            z: self.q[0],
            vz: self.v[0],
            pitch: self.q[1],
            pitch_rate: self.v[1],
            roll: self.q[2],
            roll_rate: self.v[2],
            deflection,
            reference: [[0.0; 3]; 3],
        }
    }
}
