//! The thread that runs [`MotionRemoval`] ahead of tracking ([`spawn`]), so that a
//! frame's wall time approaches max(mask, tracking) rather than their sum.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use super::pipeline::{MaskOutput, MotionRemoval};
use super::MotionError;
use crate::dataset::Frame;

/// Frames queued between the reader, the mask thread and tracking.
pub const QUEUE_CAPACITY: usize = 2;
/// Nice value of the mask thread (tracking and local mapping keep the default 0). On a
/// machine with fewer cores than busy threads the scheduler then gives the core to
/// tracking first and the masks take the rest; the bounded queue still keeps the masks
/// at most [`QUEUE_CAPACITY`] frames ahead, so tracking never runs without its mask.
pub const MASK_THREAD_NICE: i32 = 5;

/// Lowers the calling thread's priority to [`MASK_THREAD_NICE`] (Linux: the nice value
/// is per thread). Failing to is harmless: the masks are the same, only the sharing of
/// the cores changes.
fn lower_thread_priority() {
    // SAFETY: gettid and setpriority take no pointers and cannot touch memory.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, MASK_THREAD_NICE);
    }
}

/// The mask thread: frames in through a bounded queue, masks out in order.
pub struct Pipeline {
    input: Option<SyncSender<Frame>>,
    output: Receiver<Result<MaskOutput, MotionError>>,
    worker: Option<JoinHandle<()>>,
}

/// Starts `removal` in its own thread.
pub fn spawn(mut removal: MotionRemoval) -> Pipeline {
    let (in_tx, in_rx) = sync_channel::<Frame>(QUEUE_CAPACITY);
    let (out_tx, out_rx) = sync_channel(QUEUE_CAPACITY);
    let worker = std::thread::Builder::new()
        .name("motion-removal".into())
        .spawn(move || {
            lower_thread_priority();
            for frame in in_rx {
                match removal.push(frame) {
                    Ok(Some(out)) => {
                        if out_tx.send(Ok(out)).is_err() {
                            return;
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        let _ = out_tx.send(Err(e));
                        return;
                    }
                }
            }
            match removal.finish() {
                Ok(outs) => {
                    for out in outs {
                        if out_tx.send(Ok(out)).is_err() {
                            return;
                        }
                    }
                }
                Err(e) => {
                    let _ = out_tx.send(Err(e));
                }
            }
        })
        .ok();
    Pipeline {
        input: Some(in_tx),
        output: out_rx,
        worker,
    }
}

impl Pipeline {
    /// Queues a frame (blocks while the queue is full). Fails when the thread stopped.
    pub fn send(&self, frame: Frame) -> Result<(), MotionError> {
        let input = self
            .input
            .as_ref()
            .ok_or_else(|| MotionError::Pipeline("input already closed".into()))?;
        input
            .send(frame)
            .map_err(|_| MotionError::Pipeline("the mask thread has stopped".into()))
    }

    /// No more frames: the thread flushes what it holds and ends.
    pub fn close(&mut self) {
        self.input = None;
    }

    /// Next mask, in frame order; `None` after the last one.
    pub fn recv(&self) -> Option<Result<MaskOutput, MotionError>> {
        self.output.recv().ok()
    }

    /// A mask if one is ready, without blocking.
    pub fn try_recv(&self) -> Option<Result<MaskOutput, MotionError>> {
        self.output.try_recv().ok()
    }
}

/// Runs `frames` through the mask thread and hands each result to `sink` in order.
/// The caller's thread reads frames and runs `sink` (tracking, writing) while the mask
/// thread works on the next frame.
pub fn process_stream<E, I, F>(removal: MotionRemoval, frames: I, mut sink: F) -> Result<(), E>
where
    E: From<MotionError>,
    I: IntoIterator<Item = Result<Frame, E>>,
    F: FnMut(MaskOutput) -> Result<(), E>,
{
    let mut pipe = spawn(removal);
    for frame in frames {
        pipe.send(frame?)?;
        while let Some(out) = pipe.try_recv() {
            sink(out?)?;
        }
    }
    pipe.close();
    while let Some(out) = pipe.recv() {
        sink(out?)?;
    }
    Ok(())
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.input = None;
        // Drain so the worker is not blocked on a full output queue, then join it.
        while self.output.recv().is_ok() {}
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::pipeline::{DepthSource, FlowDirection, MonoResidual};
    use crate::motion::{Intrinsics, MaskConfig, Variant};

    fn frame(i: usize) -> Frame {
        let rgb = image::RgbImage::from_pixel(16, 12, image::Rgb([i as u8; 3]));
        Frame::from_rgb(i, format!("{i:06}"), i as f64, rgb)
    }

    #[test]
    fn spawned_pipeline_keeps_order() {
        let config = MaskConfig {
            variant: Variant::Off,
            ..MaskConfig::default()
        };
        let m = MotionRemoval::new(
            config,
            Intrinsics::guess(16, 12),
            DepthSource::Monocular(MonoResidual::Homography),
            FlowDirection::Backward,
            1,
            None,
            None,
        )
        .unwrap();
        let mut seen = Vec::new();
        process_stream(
            m,
            (0..7).map(|i| Ok::<_, MotionError>(frame(i))),
            |out: MaskOutput| {
                seen.push(out.frame.index);
                Ok::<_, MotionError>(())
            },
        )
        .unwrap();
        assert_eq!(seen, (0..7).collect::<Vec<_>>());
    }
}
