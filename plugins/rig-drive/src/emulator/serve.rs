//! The emulated drive's byte-level side: RS232 handshakes, USB sync and
//! stuffing, and the transmit faults.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::clock::Clock;
use crate::emulator::{EmulatorConfig, EventKind, FaultKind, Request, Shared};
use crate::protocol::{ACK_FAIL, ACK_OK, Frame, Framing, READ_OBJECT, UsbDecoder, WRITE_OBJECT};
use crate::transport::Transport;

/// How long the drive waits for the host's 'O' after its answer OpCode or CRC.
const ACK_WAIT: Duration = Duration::from_millis(100);
/// Polling interval for the stop flag.
const POLL: Duration = Duration::from_millis(10);

pub(crate) struct Server {
    transport: Box<dyn Transport>,
    framing: Framing,
    frame_timeout: Duration,
    shared: Arc<Mutex<Shared>>,
    clock: Arc<dyn Clock>,
    stop: Arc<AtomicBool>,
    inbuf: VecDeque<u8>,
}

enum Next {
    Byte(u8),
    Timeout,
    Stopped,
}

impl Server {
    pub(crate) fn new(
        transport: Box<dyn Transport>,
        config: EmulatorConfig,
        shared: Arc<Mutex<Shared>>,
        clock: Arc<dyn Clock>,
        stop: Arc<AtomicBool>,
    ) -> Self {
        Server {
            transport,
            framing: config.framing,
            frame_timeout: Duration::from_secs_f64(config.frame_timeout),
            shared,
            clock,
            stop,
            inbuf: VecDeque::new(),
        }
    }

    pub(crate) fn run(mut self) {
        match self.framing {
            Framing::Rs232 => self.run_rs232(),
            Framing::Usb => self.run_usb(),
        }
    }

    fn next(&mut self, timeout: Option<Duration>) -> Next {
        let deadline = timeout.map(|t| Instant::now() + t);
        loop {
            if let Some(b) = self.inbuf.pop_front() {
                return Next::Byte(b);
            }
            if self.stop.load(Ordering::SeqCst) {
                return Next::Stopped;
            }
            let wait = match deadline {
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return Next::Timeout;
                    }
                    (d - now).min(POLL)
                }
                None => POLL,
            };
            let mut buf = [0u8; 256];
            match self.transport.recv(&mut buf, wait) {
                Ok(n) => self.inbuf.extend(&buf[..n]),
                Err(_) => {
                    // The host end is gone (or the pty closed): nothing more to serve.
                    self.stop.store(true, Ordering::SeqCst);
                    return Next::Stopped;
                }
            }
        }
    }

    fn send(&mut self, bytes: &[u8]) {
        let _ = self.transport.send(bytes);
    }

    fn event(&self, kind: EventKind) {
        let t = self.clock.seconds();
        self.shared
            .lock()
            .expect("emulator lock")
            .drive
            .event(t, kind);
    }

    /// Whether the drive is silent now (and logs the ignored byte).
    fn silent(&self, byte: Option<u8>) -> bool {
        let t = self.clock.seconds();
        let mut sh = self.shared.lock().expect("emulator lock");
        sh.drive.advance_to(t);
        let silent = sh.drive.fault_active(t, |k| matches!(k, FaultKind::Silent));
        if silent {
            sh.drive.strike(t);
            if let Some(byte) = byte {
                sh.drive.event(t, EventKind::Ignored { byte });
            }
        }
        silent
    }

    /// Executes a request; returns the answer's wire bytes (with any transmit
    /// fault applied) and a delay, or `None` if the drive stays silent.
    fn execute(&mut self, req: &Frame) -> Option<(Vec<u8>, Duration)> {
        let t = self.clock.seconds();
        let mut sh = self.shared.lock().expect("emulator lock");
        sh.drive.advance_to(t);
        let silent = sh.drive.fault_active(t, |k| matches!(k, FaultKind::Silent));
        if silent {
            sh.drive.strike(t);
        }
        let answer = sh.drive.handle(req, t);
        sh.requests.push(Request {
            t,
            frame: req.clone(),
            answered: !silent,
        });
        if silent {
            return None;
        }
        let mut bytes = answer.encode(self.framing);
        if sh.drive.fault_active(t, |k| matches!(k, FaultKind::BadCrc)) && sh.drive.strike(t) {
            let crc = match self.framing {
                Framing::Rs232 => answer.crc_rs232(),
                Framing::Usb => answer.crc_usb(),
            } ^ 0x0101;
            bytes = match self.framing {
                Framing::Rs232 => answer.encode_rs232_with_crc(crc),
                Framing::Usb => answer.encode_usb_with_crc(crc),
            };
        }
        if sh
            .drive
            .fault_active(t, |k| matches!(k, FaultKind::DropByte))
            && sh.drive.strike(t)
        {
            let i = bytes.len() / 2;
            bytes.remove(i);
        }
        let mut delay = Duration::ZERO;
        if let Some(FaultKind::Slow { delay: d }) = sh.drive.cfg.fault.as_ref().map(|f| &f.kind) {
            let d = *d;
            if sh
                .drive
                .fault_active(t, |k| matches!(k, FaultKind::Slow { .. }))
            {
                sh.drive.strike(t);
                delay = Duration::from_secs_f64(d.max(0.0));
            }
        }
        Some((bytes, delay))
    }

    fn run_rs232(&mut self) {
        loop {
            match self.next(None) {
                Next::Byte(op) => self.rs232_request(op),
                Next::Timeout => {}
                Next::Stopped => return,
            }
        }
    }

    fn rs232_request(&mut self, op: u8) {
        if self.silent(Some(op)) {
            return;
        }
        if op != READ_OBJECT && op != WRITE_OBJECT {
            self.event(EventKind::BadRequest {
                why: format!("unknown OpCode 0x{op:02X}"),
            });
            self.send(&[ACK_FAIL]);
            return;
        }
        self.send(&[ACK_OK]);
        let lm1 = match self.next(Some(self.frame_timeout)) {
            Next::Byte(b) => b,
            Next::Timeout => return self.event(EventKind::FrameTimeout),
            Next::Stopped => return,
        };
        let want = 1 + 2 * (usize::from(lm1) + 1) + 2;
        let mut rest = vec![lm1];
        while rest.len() < want {
            match self.next(Some(self.frame_timeout)) {
                Next::Byte(b) => rest.push(b),
                Next::Timeout => return self.event(EventKind::FrameTimeout),
                Next::Stopped => return,
            }
        }
        let req = match Frame::decode_rs232(op, &rest) {
            Ok(f) => f,
            Err(e) => {
                self.event(EventKind::BadRequest { why: e.to_string() });
                self.send(&[ACK_FAIL]);
                return;
            }
        };
        self.send(&[ACK_OK]);
        let Some((bytes, delay)) = self.execute(&req) else {
            return;
        };
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
        self.send(&bytes[..1]);
        if !self.await_ack("answer OpCode") {
            return;
        }
        self.send(&bytes[1..]);
        self.await_ack("answer CRC");
    }

    /// Waits for the host's 'O'; anything else but 'F' is the start of the
    /// next request (the host gave up on this one) and is kept.
    fn await_ack(&mut self, stage: &str) -> bool {
        match self.next(Some(ACK_WAIT)) {
            Next::Byte(ACK_OK) => true,
            Next::Byte(ACK_FAIL) => {
                self.event(EventKind::Note(format!("host answered 'F' to the {stage}")));
                false
            }
            Next::Byte(other) => {
                self.event(EventKind::Note(format!(
                    "no 'O' for the {stage}: 0x{other:02X} taken as the next OpCode"
                )));
                self.inbuf.push_front(other);
                false
            }
            Next::Timeout => {
                self.event(EventKind::Note(format!("no 'O' for the {stage}")));
                false
            }
            Next::Stopped => false,
        }
    }

    fn run_usb(&mut self) {
        let mut dec = UsbDecoder::default();
        loop {
            let timeout = dec.in_frame().then_some(self.frame_timeout);
            match self.next(timeout) {
                Next::Byte(b) => match dec.push(b) {
                    Some(Ok(req)) => {
                        if let Some((bytes, delay)) = self.execute(&req) {
                            if !delay.is_zero() {
                                std::thread::sleep(delay);
                            }
                            self.send(&bytes);
                        }
                    }
                    Some(Err(e)) => self.event(EventKind::BadRequest { why: e.to_string() }),
                    None => {}
                },
                Next::Timeout => {
                    dec.reset();
                    self.event(EventKind::FrameTimeout);
                }
                Next::Stopped => return,
            }
        }
    }
}
