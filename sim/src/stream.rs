//! The stream between the can and the container: liquid in flight (a fixed
//! ring of parcels allocated once) and the share of a slow stream that
//! clings to the can instead of falling.
//!
//! Liquid that leaves the lip at time t arrives after the free-fall time
//! `sqrt(2 d / g)`, d the fall height; the exit speed is neglected (at most
//! about 0.7 m/s, it shortens a 0.15 s flight by a few tens of ms). Parcels
//! never overtake each other: a stream is a continuum, so an arrival time is
//! never earlier than the one before it.

use crate::can::G_M_S2;

/// Free-fall time from a height `fall_m` (clamped to at least 1 mm), s.
pub fn fall_time_s(fall_m: f64) -> f64 {
    (2.0 * fall_m.max(1e-3) / G_M_S2).sqrt()
}

/// Impact speed after a free fall of `fall_m`, m/s.
pub fn impact_speed_m_s(fall_m: f64) -> f64 {
    (2.0 * G_M_S2 * fall_m.max(0.0)).sqrt()
}

/// Share of the outflow that clings to the can and runs down its outside,
/// `1 / (1 + (Q / Q_cling)^2)`: all of a trickle, almost none of a full
/// stream. *Estimate*: surface tension holds a stream below a few ml/s to
/// the lip (the paper's spill at the first pour); the form is chosen smooth
/// so the controller sees no step.
pub fn cling_fraction(outflow_ml_s: f64, cling_flow_ml_s: f64) -> f64 {
    if cling_flow_ml_s <= 0.0 {
        return 0.0;
    }
    let r = outflow_ml_s.max(0.0) / cling_flow_ml_s;
    1.0 / (1.0 + r * r)
}

/// A parcel of liquid in flight.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Parcel {
    /// World time it lands, s.
    pub arrive_s: f64,
    /// Volume, m^3.
    pub volume_m3: f64,
    /// Fall height it left with, m (sets its impact speed).
    pub fall_m: f64,
    /// Outflow rate when it left, m^3/s (sets how much foam it makes).
    pub flow_m3_s: f64,
    /// Whether it left above the container's opening.
    pub over_container: bool,
}

/// Liquid in flight: a FIFO ring of parcels with a capacity fixed in
/// [`InFlight::new`]. When full, a new parcel merges into the newest one
/// (it is at most one tick younger), so the ring never grows and no liquid
/// is lost.
#[derive(Debug, Clone)]
pub struct InFlight {
    parcels: Vec<Parcel>,
    head: usize,
    len: usize,
    total_m3: f64,
    merged: u64,
}

impl InFlight {
    /// An empty ring for `capacity` parcels (at least 1). At 1 kHz a flight
    /// of 0.25 s holds 250.
    pub fn new(capacity: usize) -> InFlight {
        InFlight {
            parcels: vec![Parcel::default(); capacity.max(1)],
            head: 0,
            len: 0,
            total_m3: 0.0,
            merged: 0,
        }
    }

    /// Liquid in flight, m^3.
    pub fn volume_m3(&self) -> f64 {
        self.total_m3
    }

    /// Parcels in flight.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is in flight.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// How many parcels had to be merged because the ring was full.
    pub fn merged_count(&self) -> u64 {
        self.merged
    }

    /// Sends a parcel; its arrival is held back to the newest parcel's so
    /// that the stream keeps its order. Parcels of no volume are dropped.
    pub fn push(&mut self, mut parcel: Parcel) {
        if parcel.volume_m3 <= 0.0 {
            return;
        }
        let cap = self.parcels.len();
        if self.len > 0 {
            let last = (self.head + self.len - 1) % cap;
            let newest = &mut self.parcels[last];
            parcel.arrive_s = parcel.arrive_s.max(newest.arrive_s);
            if self.len == cap {
                // Full: fold into the newest, weighting what sets the foam.
                let v = newest.volume_m3 + parcel.volume_m3;
                let w = parcel.volume_m3 / v;
                newest.fall_m += (parcel.fall_m - newest.fall_m) * w;
                newest.flow_m3_s += (parcel.flow_m3_s - newest.flow_m3_s) * w;
                newest.volume_m3 = v;
                newest.arrive_s = parcel.arrive_s;
                newest.over_container = newest.over_container && parcel.over_container;
                self.total_m3 += parcel.volume_m3;
                self.merged += 1;
                return;
            }
        }
        let slot = (self.head + self.len) % cap;
        self.parcels[slot] = parcel;
        self.len += 1;
        self.total_m3 += parcel.volume_m3;
    }

    /// Takes the oldest parcel if it has landed by `now_s`.
    pub fn pop_arrived(&mut self, now_s: f64) -> Option<Parcel> {
        if self.len == 0 {
            return None;
        }
        let p = self.parcels[self.head];
        if p.arrive_s > now_s {
            return None;
        }
        self.head = (self.head + 1) % self.parcels.len();
        self.len -= 1;
        self.total_m3 -= p.volume_m3;
        if self.len == 0 {
            // Drop the rounding left by many additions and subtractions.
            self.total_m3 = 0.0;
        }
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parcel(arrive_s: f64, volume_m3: f64) -> Parcel {
        Parcel {
            arrive_s,
            volume_m3,
            fall_m: 0.1,
            flow_m3_s: 1e-5,
            over_container: true,
        }
    }

    #[test]
    fn in_flight_full_ring_merges_works() {
        let mut ring = InFlight::new(3);
        for i in 0..10 {
            ring.push(parcel(1.0 + i as f64 * 0.001, 1e-6));
        }
        assert_eq!(ring.len(), 3);
        assert_eq!(ring.merged_count(), 7);
        assert!((ring.volume_m3() - 1e-5).abs() < 1e-18);
        let mut got = 0.0;
        while let Some(p) = ring.pop_arrived(2.0) {
            got += p.volume_m3;
        }
        assert!((got - 1e-5).abs() < 1e-18);
        assert_eq!(ring.volume_m3(), 0.0);
    }

    #[test]
    fn in_flight_keeps_order_works() {
        let mut ring = InFlight::new(8);
        ring.push(parcel(0.2, 1e-6));
        ring.push(parcel(0.1, 1e-6));
        assert!(ring.pop_arrived(0.15).is_none());
        assert!(ring.pop_arrived(0.2).is_some());
        assert!(ring.pop_arrived(0.2).is_some());
    }

    #[test]
    fn cling_fraction_is_smooth_works() {
        assert_eq!(cling_fraction(0.0, 2.0), 1.0);
        assert_eq!(cling_fraction(2.0, 2.0), 0.5);
        assert!(cling_fraction(40.0, 2.0) < 0.003);
        assert!((fall_time_s(0.1) - 0.1428).abs() < 1e-3);
    }
}
