//! One step of the tracker in contact: each hypothesis predicted, gated
//! and associated with the step's zero set, scored, pruned and ranked.

use nalgebra::Vector3;

use super::contact_tracker::ContactTracker;
use super::options::NOISE_WINDOW;
use super::track::{MAX_TRACKS, PRUNE, Track, absorb, predict};
use crate::localize::velocity::MotionStatus;
use crate::spatial::Twist;

impl ContactTracker {
    /// One step of the hypotheses: predict, score, associate, give birth.
    pub(super) fn update(&mut self, t: f64, tw: &Twist, dt: f64) {
        let at_impact = t - self.impact_time <= self.settle();
        let vmax = self.speed(tw);
        self.max_speed = self.max_speed.max(vmax);
        for tr in &mut self.tracks {
            tr.seen = false;
        }
        // A slow step is still scored: its noise floor makes every
        // hypothesis about as likely, so it weighs by what it can tell. Only
        // a motion that does not localize at all is skipped.
        if self.candidates.status != MotionStatus::Ok {
            return;
        }
        self.gather();
        let s = self.localizer.surface();
        let r = s.radius().max(1e-9);
        let w = tw.angular.norm();
        let sigma = self.sigma(vmax);
        // How far a contact may slide over the surface in a step, and the
        // zero set's position noise.
        let slide = 0.5 * vmax * dt;
        let pos_noise = (sigma / w.max(vmax / r)).min(r);
        let gate = self
            .options
            .max_jump
            .unwrap_or(2.0 * vmax * dt + 3.0 * pos_noise);
        // The fastest a contact migrates over the link: sliding at the
        // link's largest point speed plus rolling over an obstacle of up to
        // ten link radii.
        let vcap = vmax + w * 10.0 * r;
        // How fast that rate may change: the link's point speed over the
        // settling time.
        let acc = vcap / self.settle().max(dt);
        // Score every track at its predicted place, once the impact has
        // settled: while the contact compresses, `c_n` at the contact is
        // the compression rate, not zero, and its zero set sweeps over the
        // face; the hypotheses alive at the end of the impact window start
        // level but for eq. 9.
        let mut used = [false; 256];
        // Each hypothesis' position variance, once per step (the gates
        // below read it for every track).
        let mut mvar = [0.0f64; 256];
        for (j, h) in self.hypos.iter().enumerate().take(256) {
            mvar[j] = self.meas_var(h, tw, r);
        }
        for i in 0..if at_impact { 0 } else { self.tracks.len() } {
            let tr = self.tracks[i];
            let pred = tr.point + tr.velocity * dt;
            let l = self.llr(&tr, &pred, tw, sigma, slide, dt);
            self.tracks[i].score += l;
        }
        // The data's noise: the best face hypothesis' `c_n` where it was
        // predicted (its residual, if it is the contact).
        if !at_impact {
            if let Some(b) = self
                .tracks
                .iter()
                .filter(|t| !t.is_cone)
                .max_by(|a, b| a.total().total_cmp(&b.total()))
            {
                // Its innovation has the variance of `c_n`'s noise plus that
                // of the prediction, `g^2 var`: only the excess is noise.
                let pred = b.point + b.velocity * dt;
                let y = b.normal.dot(&tw.point_velocity(&pred));
                let g = b.normal.cross(&tw.angular).norm();
                let pv = b.var + 2.0 * dt * b.cov_pv + dt * dt * b.var_v;
                let a = (dt / NOISE_WINDOW).min(1.0);
                self.resid += a * ((y * y - g * g * pv).max(0.0) - self.resid);
            }
        }
        // Associate: each track takes the nearest free hypothesis within the
        // gate, best tracks first.
        let mut order: [usize; MAX_TRACKS] = std::array::from_fn(|i| i);
        let nt = self.tracks.len();
        order[..nt].sort_by(|&a, &b| self.tracks[b].total().total_cmp(&self.tracks[a].total()));
        for &i in &order[..nt] {
            let tr = self.tracks[i];
            let pred = tr.point + tr.velocity * dt;
            // An unmatched track coasts at its last rate; where it may be
            // grows with the time unseen.
            // Only a hypothesis on the same piece of surface continues a
            // track (the same normal, or an edge with the same cone): a face
            // track passing near an edge does not become the edge; the
            // contact moving onto the edge hands its odds over instead
            // (below).
            // The gate is the larger of the physical one and three standard
            // deviations of the innovation (the track's predicted spread
            // and the hypothesis' own): a track that coasted through steps
            // that told little (the link barely turning) is uncertain, and
            // finds its contact again on its piece where the physical gate
            // alone would leave it stranded.
            let phys = gate + 0.5 * vmax * tr.unseen;
            let pv = tr.var + 2.0 * dt * tr.cov_pv + dt * dt * tr.var_v;
            let mut best = (f64::INFINITY, usize::MAX);
            for (j, h) in self.hypos.iter().enumerate().take(256) {
                if used[j] {
                    continue;
                }
                let d2 = (h.point - pred).norm_squared();
                if d2 >= best.0 * best.0 {
                    continue;
                }
                let same = h.is_cone == tr.is_cone && h.normal_key().dot(&tr.normal_key()) > 0.98;
                let g2 = (phys * phys).max(9.0 * (pv + mvar[j]));
                if same && d2 <= g2 {
                    best = (d2.sqrt(), j);
                }
            }
            predict(&mut self.tracks[i], dt, acc);
            if best.1 != usize::MAX {
                used[best.1] = true;
                let h = self.hypos[best.1];
                let mv = self.meas_var(&h, tw, r);
                let t = &mut self.tracks[i];
                absorb(t, &h, pred, mv, vcap);
            } else {
                self.tracks[i].unseen += dt;
            }
        }
        // A track still unmatched takes a free hypothesis on the same piece
        // of surface (the same normal or cone) within the distance a point
        // of the link can travel at its largest speed over the time the track
        // has been unseen, and at least over the lead time: the zero set of
        // a face jumps with the noise when the link slows down, and the
        // contact stays on its face. A hypothesis on another face is never
        // such a continuation (the mirror of a contact across a thin link
        // is as near as the noise, and eq. 9 tells them apart).
        let lead = self.lead();
        for &i in &order[..nt] {
            if self.tracks[i].seen {
                continue;
            }
            let tr = self.tracks[i];
            let reach = gate + vmax * tr.unseen.max(lead);
            let mut best = (reach, usize::MAX);
            for (j, h) in self.hypos.iter().enumerate().take(256) {
                let same = h.is_cone == tr.is_cone && h.normal_key().dot(&tr.normal_key()) > 0.98;
                let d = (h.point - tr.point).norm();
                if !used[j] && same && d <= best.0 {
                    best = (d, j);
                }
            }
            if best.1 != usize::MAX {
                used[best.1] = true;
                let h = self.hypos[best.1];
                let mv = self.meas_var(&h, tw, r);
                let t = &mut self.tracks[i];
                t.velocity = Vector3::zeros();
                let at = t.point;
                absorb(t, &h, at, mv, vcap);
            }
        }
        // A track that has just lost its support hands its odds, halved, to
        // the supported tracks next to it (the contact slid off the end of
        // a face onto its edge, which was a weak hypothesis of its own until
        // then). "Next to": as far as a point of the link travels at its
        // largest speed over the lead time.
        // (How far its point travels, not the gate: the gate grows with
        // the zero set's noise, which near rest spans the whole link.)
        let reach = vmax * (2.0 * dt + lead);
        for i in 0..nt {
            let lost = self.tracks[i];
            if lost.seen || lost.unseen > dt * 1.5 {
                continue;
            }
            for j in 0..nt {
                let t = &mut self.tracks[j];
                if t.seen && (t.point - lost.point).norm() <= reach {
                    let want = lost.total() - std::f64::consts::LN_2;
                    if t.total() < want {
                        t.score = want - t.eq9;
                    }
                }
            }
        }
        // Eq. 9 holds for the material point struck at impact, which is
        // where the contact is while the impact settles (the zero set only
        // reaches it once the contact has stopped compressing): within the
        // impact window each track born there is tested where it is now,
        // and the result is kept once the window has passed.
        if at_impact {
            for i in 0..self.tracks.len() {
                let tr = self.tracks[i];
                if tr.at_impact {
                    self.tracks[i].eq9 = self.eq9(&tr.point, &tr.cone);
                }
            }
        }
        // Births. An edge starts below a face by its prior share.
        let edge_prior = (self.options.edge_radius.max(1e-300) / r).min(1.0).ln();
        let best_total = self
            .tracks
            .iter()
            .map(|t| t.total())
            .fold(f64::NEG_INFINITY, f64::max);
        for j in 0..self.hypos.len().min(256) {
            if used[j] || self.tracks.len() >= MAX_TRACKS {
                continue;
            }
            let h = self.hypos[j];
            let born_at_impact = at_impact || self.tracks.is_empty();
            let eq9 = if born_at_impact {
                self.eq9(&h.point, &h.cone)
            } else {
                0.0
            };
            // A hypothesis born next to a track that lost its support this
            // step continues that track (the contact slid off a face onto
            // its edge): it inherits the track's odds, halved. "Next to" is
            // as far as a point of the link travels at its largest speed
            // over the lead time. One born anywhere else is a new contact,
            // which the prior puts `switch_penalty` below the best.
            let reach = gate + vmax * self.lead();
            let heir = self
                .tracks
                .iter()
                .filter(|t| !t.seen && (t.point - h.point).norm() <= reach)
                .map(|t| t.total())
                .fold(f64::NEG_INFINITY, f64::max);
            // The prior odds against a new contact grow with its distance
            // from the best hypothesis, in units of that reach: within one
            // sustained contact the contact point does not leap across the
            // link.
            let far = self
                .tracks
                .iter()
                .filter(|t| t.total() >= best_total - 1e-9)
                .map(|t| (t.point - h.point).norm())
                .fold(f64::INFINITY, f64::min);
            let far = if far.is_finite() {
                far / reach.max(1e-12)
            } else {
                0.0
            };
            let fresh = best_total - self.options.switch_penalty * (1.0 + far);
            let score = if born_at_impact || !best_total.is_finite() {
                0.0
            } else if heir.is_finite() {
                heir.max(fresh) - std::f64::consts::LN_2
            } else {
                fresh
            } + if h.is_cone { edge_prior } else { 0.0 };
            self.tracks.push(Track {
                point: h.point,
                normal: h.normal,
                cone: h.cone,
                is_cone: h.is_cone,
                velocity: Vector3::zeros(),
                score,
                at_impact: born_at_impact,
                eq9,
                seen: true,
                unseen: 0.0,
                var: self.meas_var(&h, tw, r),
                cov_pv: 0.0,
                var_v: vmax * vmax,
            });
        }
        // Merge tracks that met (keep the more probable; their odds add),
        // and drop the hopeless ones.
        let merge = (0.5 * gate).max(1e-6);
        let mut i = 0;
        while i < self.tracks.len() {
            let mut j = i + 1;
            while j < self.tracks.len() {
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                if (a.point - b.point).norm() <= merge
                    && a.is_cone == b.is_cone
                    && a.normal_key().dot(&b.normal_key()) > 0.98
                {
                    let (a, b) = (self.tracks[i].total(), self.tracks[j].total());
                    let m = a.max(b);
                    let sum = m + ((a - m).exp() + (b - m).exp()).ln();
                    let keep = if a >= b { i } else { j };
                    let mut t = self.tracks[keep];
                    t.score = sum - t.eq9;
                    self.tracks[i] = t;
                    self.tracks.swap_remove(j);
                } else {
                    j += 1;
                }
            }
            i += 1;
        }
        let best = self
            .tracks
            .iter()
            .map(|t| t.total())
            .fold(f64::NEG_INFINITY, f64::max);
        self.tracks.retain(|t| t.total() >= best - PRUNE);
        // Re-anchor the scores so they stay small over long contacts.
        if best.is_finite() {
            for t in &mut self.tracks {
                t.score -= best;
            }
        }
    }
}
