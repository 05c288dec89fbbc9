//! Scan paths: parallel tracks from the scene, or an AdditiveFOAM-style file,
//! turned into timed straight segments the laser follows.

use serde::Serialize;

pub use crate::formats::scanpath::Segment;

/// Where the beam is at one instant.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct BeamState {
    /// Beam centre (x, y), m.
    pub position: [f64; 2],
    /// Beam power, W (0 when off).
    pub power: f64,
    /// Travel direction (unit vector) of the current segment.
    pub direction: [f64; 2],
    /// Speed, m/s.
    pub speed: f64,
}

/// A timed scan path.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct ScanPath {
    pub segments: Vec<Segment>,
}

/// Parallel tracks, as the `[scan]` section describes them.
#[derive(Debug, Clone, Copy)]
pub struct Tracks {
    /// Start of the first track (x, y), m.
    pub start: [f64; 2],
    /// Direction of the first track, rad from +x.
    pub direction: f64,
    /// Track length, m.
    pub length: f64,
    /// Hatch spacing, m.
    pub hatch: f64,
    /// Number of tracks.
    pub count: u32,
    /// Alternate direction on odd tracks.
    pub serpentine: bool,
    /// Scan speed, m/s.
    pub speed: f64,
    /// Beam power, W.
    pub power: f64,
}

impl ScanPath {
    /// Tracks side by side; the hatch offset is to the left of the first
    /// track's direction. Jumps between tracks take no time.
    pub fn from_tracks(t: &Tracks) -> ScanPath {
        let d = [t.direction.cos(), t.direction.sin()];
        let left = [-d[1], d[0]];
        let mut segments = Vec::with_capacity(2 * t.count as usize);
        let mut time = 0.0;
        let mut last_end: Option<[f64; 2]> = None;
        for i in 0..t.count {
            let off = t.hatch * i as f64;
            let a = [t.start[0] + left[0] * off, t.start[1] + left[1] * off];
            let b = [a[0] + d[0] * t.length, a[1] + d[1] * t.length];
            let (from, to) = if t.serpentine && i % 2 == 1 { (b, a) } else { (a, b) };
            if let Some(prev) = last_end {
                segments.push(Segment { from: prev, to: from, power: 0.0, t_start: time, duration: 0.0 });
            }
            let duration = t.length / t.speed;
            segments.push(Segment { from, to, power: t.power, t_start: time, duration });
            time += duration;
            last_end = Some(to);
        }
        ScanPath { segments }
    }

    /// Time at which the last segment ends, s.
    pub fn end_time(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t_start + s.duration)
    }

    /// Largest beam speed on any lit segment, m/s.
    pub fn max_speed(&self) -> f64 {
        self.segments
            .iter()
            .filter(|s| s.duration > 0.0 && s.power > 0.0)
            .map(|s| dist(s.from, s.to) / s.duration)
            .fold(0.0, f64::max)
    }

    /// Largest beam power on the path, W.
    pub fn max_power(&self) -> f64 {
        self.segments.iter().map(|s| s.power).fold(0.0, f64::max)
    }

    /// Rotate the whole path by `angle` rad about `centre`.
    pub fn rotated(&self, angle: f64, centre: [f64; 2]) -> ScanPath {
        let (s, c) = angle.sin_cos();
        let rot = |p: [f64; 2]| {
            let (x, y) = (p[0] - centre[0], p[1] - centre[1]);
            [centre[0] + c * x - s * y, centre[1] + s * x + c * y]
        };
        ScanPath {
            segments: self.segments.iter().map(|g| Segment { from: rot(g.from), to: rot(g.to), ..*g }).collect(),
        }
    }

    /// The beam at time `t`, s. After the path ends the beam is off at the last point.
    pub fn beam_at(&self, t: f64) -> BeamState {
        let off = |p: [f64; 2]| BeamState { position: p, power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
        let Some(first) = self.segments.first() else {
            return off([0.0, 0.0]);
        };
        if t < first.t_start {
            return off(first.from);
        }
        // Segments are sorted in time: the first one that ends after t holds t
        // (zero-duration jumps end where they start and are skipped).
        let idx = self.segments.partition_point(|s| s.t_start + s.duration <= t);
        let Some(s) = self.segments.get(idx) else {
            return off(self.segments[self.segments.len() - 1].to);
        };
        if t < s.t_start {
            return off(s.from);
        }
        let f = ((t - s.t_start) / s.duration).clamp(0.0, 1.0);
        let len = dist(s.from, s.to);
        let direction = if len > 0.0 { [(s.to[0] - s.from[0]) / len, (s.to[1] - s.from[1]) / len] } else { [1.0, 0.0] };
        BeamState {
            position: [s.from[0] + f * (s.to[0] - s.from[0]), s.from[1] + f * (s.to[1] - s.from[1])],
            power: s.power,
            direction,
            speed: len / s.duration,
        }
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_lines_and_spots() {
        let text =
            "Mode X Y Z Power tParam\n1 0 0 0 0 0\n0 1e-3 0 0 200 1.0\n1 1e-3 1e-4 0 0 1e-4\n0 0 1e-4 0 200 2.0\n";
        let p = ScanPath { segments: crate::formats::scanpath::parse_scan_path(text).expect("valid") };
        assert!((p.end_time() - (1e-3 + 1e-4 + 0.5e-3)).abs() < 1e-15);
        let b = p.beam_at(0.5e-3);
        assert!((b.position[0] - 0.5e-3).abs() < 1e-12);
        assert_eq!(b.power, 200.0);
        assert_eq!(p.beam_at(1.05e-3).power, 0.0);
    }

    fn three() -> ScanPath {
        ScanPath::from_tracks(&Tracks {
            start: [1e-4, 1e-4],
            direction: 0.0,
            length: 5e-4,
            hatch: 1e-4,
            count: 3,
            serpentine: true,
            speed: 1.0,
            power: 200.0,
        })
    }

    #[test]
    fn serpentine_tracks_alternate_and_take_length_over_speed() {
        let p = three();
        assert!((p.end_time() - 1.5e-3).abs() < 1e-15);
        let b = p.beam_at(0.25e-3);
        assert!((b.position[0] - 3.5e-4).abs() < 1e-12 && (b.position[1] - 1e-4).abs() < 1e-15);
        // Second track runs backwards at y = 2e-4.
        let b = p.beam_at(0.75e-3);
        assert!((b.position[0] - 3.5e-4).abs() < 1e-12 && (b.position[1] - 2e-4).abs() < 1e-15);
        assert!(b.direction[0] < 0.0);
        assert_eq!(p.beam_at(2e-3).power, 0.0);
        assert_eq!(p.beam_at(0.1e-3).power, 200.0);
    }

    #[test]
    fn rotation_keeps_lengths() {
        let p = three().rotated(std::f64::consts::FRAC_PI_2, [0.0, 0.0]);
        let s = p.segments[0];
        assert!((dist(s.from, s.to) - 5e-4).abs() < 1e-15);
        assert!((s.from[0] + 1e-4).abs() < 1e-15);
    }
}
