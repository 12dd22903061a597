//! Flights: when the body leaves the floor, how it flies and where it takes off
//! from (method point 7 of the [parent module](super)).

use super::*;

/// A ballistic flight: the root at take-off and its velocity then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Flight {
    pub(super) start: f64,
    pub(super) from: Vec3,
    pub(super) velocity: Vec3,
}

impl Flight {
    /// The root at `time` under gravity alone.
    fn at(&self, time: f64) -> Vec3 {
        let tau = (time - self.start).max(0.0) as f32;
        self.from + self.velocity * tau - Vec3::Y * (0.5 * GRAVITY * tau * tau)
    }

    /// Whether the body is coming down at `time`.
    fn falling(&self, time: f64) -> bool {
        self.velocity.y - GRAVITY * (time - self.start).max(0.0) as f32 <= 0.0
    }
}

impl RootMotion {
    /// Decides whether the body flies this frame and, if it does, where its root is.
    /// Uses the unlevelled shape of this frame (`relative`).
    pub(super) fn airborne(&mut self, time: f64, support: Support) -> Option<Vec3> {
        let lowest = self.relative.iter().map(|p| p.y).reduce(f32::min)?;
        let on_floor = -lowest;
        if let Some(flight) = self.flight {
            let ball = flight.at(time);
            let touched = ball.y <= on_floor && flight.falling(time);
            if support == Support::Loaded || touched {
                self.flight = None;
                self.climb = self
                    .climb
                    .map(|_| flight.velocity.y - GRAVITY * (time - flight.start) as f32);
                self.track.clear();
                self.landed_in_free_fall = support == Support::FreeFall;
                if ball.y > on_floor {
                    self.settle = Some((time, ball.y - on_floor));
                }
                return None;
            }
            return Some(Vec3::new(ball.x, ball.y.max(on_floor), ball.z));
        }
        let (Some(last), true) = (self.last_time, self.started) else {
            return None;
        };
        if support != Support::FreeFall || self.landed_in_free_fall {
            return None;
        }
        let mut velocity = take_off_velocity(&self.track)?;
        if let Some(up) = self.climb {
            velocity.y = up;
        }
        if velocity.y < MIN_TAKE_OFF {
            return None;
        }
        let flight = Flight {
            start: last,
            from: self.root,
            velocity,
        };
        self.flight = Some(flight);
        self.settle = None;
        let ball = flight.at(time);
        Some(Vec3::new(ball.x, ball.y.max(on_floor), ball.z))
    }
}

/// How far back the take-off's upward velocity is fitted (without accelerometers'
/// vertical acceleration), seconds.
const TAKE_OFF_WINDOW: f64 = 0.1;

/// How far back the take-off's velocity across the floor is averaged, seconds.
pub(super) const TAKE_OFF_RUN: f64 = 0.3;

/// Horizontal root speed at take-off, m/s, up to which a jump is taken as straight up
/// (and by which a faster one's is reduced): the hips' sway over the feet while pushing
/// off, not a run-up.
const STRAIGHT_UP: f32 = 0.3;

/// Slowest upward take-off, m/s, that starts a flight (a hop lower than 0.5 mm is none).
const MIN_TAKE_OFF: f32 = 0.1;

/// Time constant, seconds, of the blend of the accelerometers' vertical velocity (sharp,
/// but drifting with their bias) into the legs' (noisy, but without drift).
pub(super) const CLIMB_BLEND: f32 = 1.0;

/// Time constant, seconds, over which a body the accelerometers felt land while it was
/// still above the floor settles onto it.
pub(super) const SETTLE_TIME: f32 = 0.05;

/// The root's velocity at the newest entry of `track` (roots of the last
/// [`TAKE_OFF_RUN`]). Upwards: a least-squares parabola through the heights of the last
/// [`TAKE_OFF_WINDOW`], differentiated there (a straight line would lag half the window
/// behind a body decelerating at take-off). Across the floor: the mean over the whole
/// track (the pins make the horizontal root step, frame to frame, and a push-off moves
/// the hips back and forth over the feet by more than a jump's run-up would). `None`
/// with fewer than four roots or under 30 ms of them in the window.
fn take_off_velocity(track: &VecDeque<(f64, Vec3)>) -> Option<Vec3> {
    let &(t_end, end) = track.back()?;
    let &(t_first, first) = track.front()?;
    let recent = track
        .iter()
        .filter(|&&(t, _)| t >= t_end - TAKE_OFF_WINDOW - 1e-9);
    let t_start = recent.clone().next()?.0;
    let span = t_end - t_start;
    if recent.clone().count() < 4 || span < 0.03 {
        return None;
    }
    // y = a + b u + c u², u = (t − t_end) / span in −1..=0; the velocity is b / span.
    let (mut s, mut sy) = ([0.0f64; 5], [0.0f64; 3]);
    for &(t, r) in recent {
        let u = (t - t_end) / span;
        let mut p = 1.0;
        for k in s.iter_mut() {
            *k += p;
            p *= u;
        }
        let y = f64::from(r.y);
        sy[0] += y;
        sy[1] += y * u;
        sy[2] += y * u * u;
    }
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det = det3(m);
    if det.abs() < 1e-12 {
        return None;
    }
    // Cramer's rule for b (the middle unknown).
    let mb = [
        [m[0][0], sy[0], m[0][2]],
        [m[1][0], sy[1], m[1][2]],
        [m[2][0], sy[2], m[2][2]],
    ];
    let up = (det3(mb) / det / span) as f32;
    let across = ((end - first) / (t_end - t_first) as f32).xz();
    // Slower than `STRAIGHT_UP` across the floor, a take-off is straight up: the hips
    // sway over the feet while pushing off. Faster, it is a run-up, less that sway.
    let speed = across.length();
    let across = if speed > STRAIGHT_UP {
        across * (1.0 - STRAIGHT_UP / speed)
    } else {
        Vec2::ZERO
    };
    Some(Vec3::new(across.x, up, across.y))
}

fn det3(m: [[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}
