//! The estimator process's work on wire frames, free of shared memory, files and clocks:
//! what `estimator run` does with each frame, each quiet period and at the end, in pieces a
//! test can call. The process shell (`estimator run`) only moves samples between these and
//! iceoryx2, stamps times and writes the files.

use shm_types::{EstimateFlags, ForceEstimate, FrameFlags, SensorFrame};
use vehicle_model::sensors::Frame;

use crate::smoother::SmootherError;
use crate::stage::{EstimatorStage, StageSettings};

/// What the estimator process counted (the `--summary-json` object, with `process`,
/// `cpu_s` and `peak_rss_kib` added by the shell).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RunCounters {
    /// Frames taken from the frames service (end-of-stream signals not counted).
    pub frames_received: u64,
    /// Frames estimated.
    pub frames_estimated: u64,
    /// Frames missing from the sequence, replaced by predict steps (the filter's count).
    pub frames_missing: u64,
    /// Frames whose wire form was invalid (wrong version, channel count, sensor set): not
    /// estimated.
    pub frames_rejected: u64,
    /// Estimates published.
    pub estimates_published: u64,
    /// Estimates that some subscriber did not get (a live hop's full buffer).
    pub estimates_undelivered: u64,
    /// Times the frame source restarted (a new source epoch).
    pub source_restarts: u64,
    /// Heartbeats published.
    pub heartbeats: u64,
    /// The smoother's lag (frames).
    pub smoothing_lag_frames: usize,
    /// Frames whose correction the smoother found off its design's steady gain.
    pub frames_off_gain: u64,
    /// Whether the current source is a lossless replay.
    pub lossless: bool,
}

/// A change of frame source: the shell sets the estimates' backpressure to follow it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SourceChange {
    /// The new source is a lossless replay (its frames carry [`FrameFlags::LOSSLESS`]).
    pub lossless: bool,
    /// There was a source before it (a restart, not the first frame).
    pub restart: bool,
}

/// What one frame gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameOutput {
    /// An estimate to record and publish (stamps and epoch are the shell's).
    Estimate(ForceEstimate),
    /// The source's end-of-stream signal, to pass on.
    EndOfStream(ForceEstimate),
    /// The frame was rejected (counted in [`RunCounters::frames_rejected`]).
    Rejected,
}

/// The result of [`EstimatorService::on_frame`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameStep {
    /// `Some` on the first frame of a source.
    pub source: Option<SourceChange>,
    /// The frame's output.
    pub output: FrameOutput,
}

/// The estimator process's state: the stage and its counters, the source followed.
pub struct EstimatorService {
    stage: EstimatorStage,
    counters: RunCounters,
    source_epoch: Option<u64>,
    end_of_stream: bool,
    last_seq: u64,
}

impl EstimatorService {
    /// A service estimating with these settings.
    pub fn new(settings: StageSettings) -> Self {
        let counters = RunCounters {
            smoothing_lag_frames: settings.smoothing_lag,
            ..RunCounters::default()
        };
        EstimatorService {
            stage: EstimatorStage::new(settings),
            counters,
            source_epoch: None,
            end_of_stream: false,
            last_seq: 0,
        }
    }

    /// The service with each axle's radius carried from an earlier run
    /// ([`EstimatorStage::with_carried_radii`]). Call it before the first frame.
    pub fn with_carried_radii(
        mut self,
        radii: &[Option<crate::calibration::RadiusRatio>; vehicle_model::N_WHEELSETS],
    ) -> Self {
        self.stage = self.stage.with_carried_radii(radii);
        self
    }

    /// The stage (its calibration, for the state file at the end of a run).
    pub fn stage(&self) -> &EstimatorStage {
        &self.stage
    }

    /// Take one frame from the wire. The estimate is the stage's record of it
    /// ([`EstimatorStage::estimate`]), bit-identical to `estimator offline` on the same frames.
    pub fn on_frame(&mut self, frame: &SensorFrame) -> Result<FrameStep, SmootherError> {
        if frame.flags().contains(FrameFlags::END_OF_STREAM) {
            self.end_of_stream = true;
            let eos = ForceEstimate::signal(EstimateFlags::END_OF_STREAM, frame.seq, frame.t, 0);
            return Ok(FrameStep {
                source: None,
                output: FrameOutput::EndOfStream(eos),
            });
        }
        self.counters.frames_received += 1;
        let mut source = None;
        if self.source_epoch != Some(frame.source_epoch) {
            let restart = self.source_epoch.is_some();
            if restart {
                self.counters.source_restarts += 1;
            }
            let lossless = frame.flags().contains(FrameFlags::LOSSLESS);
            self.counters.lossless = lossless;
            source = Some(SourceChange { lossless, restart });
        }
        self.source_epoch = Some(frame.source_epoch);
        let Ok((f, set)) = Frame::from_wire(frame) else {
            self.counters.frames_rejected += 1;
            return Ok(FrameStep {
                source,
                output: FrameOutput::Rejected,
            });
        };
        let e = self.stage.estimate(&f, set)?;
        self.counters.frames_estimated += 1;
        self.counters.frames_missing = e.frames_missing;
        self.last_seq = e.seq;
        Ok(FrameStep {
            source,
            output: FrameOutput::Estimate(e),
        })
    }

    /// A heartbeat, for when no frame has come for a while: it carries the last frame's seq
    /// and the frames received so far. Counted.
    pub fn heartbeat(&mut self) -> ForceEstimate {
        let mut hb = ForceEstimate::signal(EstimateFlags::HEARTBEAT, self.last_seq, f64::NAN, 0);
        hb.frames_received = self.counters.frames_received;
        self.counters.heartbeats += 1;
        hb
    }

    /// Count one estimate published; `delivered_to_all`: every subscriber took it.
    pub fn count_published(&mut self, delivered_to_all: bool) {
        self.counters.estimates_published += 1;
        if !delivered_to_all {
            self.counters.estimates_undelivered += 1;
        }
    }

    /// Count a heartbeat or end-of-stream signal some subscriber did not get.
    pub fn count_undelivered_signal(&mut self) {
        self.counters.estimates_undelivered += 1;
    }

    /// The source signalled its end.
    pub fn end_of_stream(&self) -> bool {
        self.end_of_stream
    }

    /// The counters so far, the smoother's off-gain frames included.
    pub fn counters(&self) -> RunCounters {
        RunCounters {
            frames_off_gain: self.stage.off_gain_frames(),
            ..self.counters
        }
    }
}

impl RunCounters {
    /// The one-line report `estimator run` prints at exit.
    pub fn summary_line(&self, cpu_s: f64, run_s: f64) -> String {
        format!(
            "estimator: received {} frames, estimated {}, missing {}, rejected {}; published {} estimates ({} not delivered to every subscriber); smoothing lag {} frames, {} frames off its gain; CPU {:.2} s in {:.1} s",
            self.frames_received,
            self.frames_estimated,
            self.frames_missing,
            self.frames_rejected,
            self.estimates_published,
            self.estimates_undelivered,
            self.smoothing_lag_frames,
            self.frames_off_gain,
            cpu_s,
            run_s
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_model::{AdhesionLevel, Scenario, SensorSet, Simulation, VehicleParams};

    /// 0.3 s of a dry run, on the wire as the gateway publishes them.
    fn wire_frames(epoch: u64, flags: FrameFlags) -> Vec<SensorFrame> {
        let p = VehicleParams::ward2011();
        let s = Scenario::constant(AdhesionLevel::Dry);
        Simulation::new(&p, &s, 0.3)
            .unwrap()
            .map(|x| x.frame().to_wire(SensorSet::FullState, epoch, flags))
            .collect()
    }

    #[test]
    fn estimates_equal_the_stage_offline_and_the_counts_add_up() {
        let frames = wire_frames(7, FrameFlags::LOSSLESS);
        let mut service = EstimatorService::new(StageSettings::shipped());
        let mut offline = EstimatorStage::new(StageSettings::shipped());
        let mut first = None;
        for (k, w) in frames.iter().enumerate() {
            let step = service.on_frame(w).unwrap();
            if k == 0 {
                first = step.source;
            } else {
                assert_eq!(step.source, None);
            }
            let (f, set) = Frame::from_wire(w).unwrap();
            let want = offline.estimate(&f, set).unwrap();
            match step.output {
                FrameOutput::Estimate(e) => {
                    assert_eq!(e.force.map(f64::to_bits), want.force.map(f64::to_bits));
                    assert_eq!(e.smoothed.seq, want.smoothed.seq);
                }
                other => panic!("frame {k}: {other:?}"),
            }
            service.count_published(k % 100 != 0);
        }
        assert_eq!(
            first,
            Some(SourceChange {
                lossless: true,
                restart: false
            })
        );
        let c = service.counters();
        let n = frames.len() as u64;
        assert_eq!(n, 301, "0.3 s at 1 kHz, both ends");
        assert_eq!((c.frames_received, c.frames_estimated), (n, n));
        assert_eq!((c.estimates_published, c.estimates_undelivered), (n, 4));
        assert!(c.lossless && c.source_restarts == 0);
        assert_eq!(
            c.smoothing_lag_frames,
            StageSettings::shipped().smoothing_lag
        );
    }

    #[test]
    fn a_new_epoch_is_a_restart_a_bad_frame_is_rejected_and_the_end_is_passed_on() {
        let mut service = EstimatorService::new(StageSettings::shipped());
        let live = wire_frames(1, FrameFlags::empty());
        service.on_frame(&live[0]).unwrap();
        service.on_frame(&live[1]).unwrap();
        let mut bad = live[2];
        bad.version = bad.version.wrapping_add(1);
        assert_eq!(
            service.on_frame(&bad).unwrap().output,
            FrameOutput::Rejected
        );
        let replay = wire_frames(2, FrameFlags::LOSSLESS);
        let step = service.on_frame(&replay[0]).unwrap();
        assert_eq!(
            step.source,
            Some(SourceChange {
                lossless: true,
                restart: true
            })
        );
        let hb = service.heartbeat();
        assert!(hb.flags().contains(EstimateFlags::HEARTBEAT));
        assert_eq!(hb.frames_received, 4);
        let mut eos = replay[1];
        eos.flags |= FrameFlags::END_OF_STREAM.bits();
        let step = service.on_frame(&eos).unwrap();
        assert!(matches!(step.output, FrameOutput::EndOfStream(e)
            if e.flags().contains(EstimateFlags::END_OF_STREAM)));
        assert!(service.end_of_stream());
        let c = service.counters();
        assert_eq!(
            (c.frames_received, c.frames_estimated, c.frames_rejected),
            (4, 3, 1)
        );
        assert_eq!((c.source_restarts, c.heartbeats), (1, 1));
        assert!(
            c.summary_line(0.5, 1.0)
                .contains("received 4 frames, estimated 3")
        );
    }
}
