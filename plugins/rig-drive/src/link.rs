//! The host side of one request/answer exchange in either framing, with
//! reply timeouts and transaction statistics.

use std::collections::VecDeque;
use std::io::{self, Write};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::clock::Clock;
use crate::protocol::{ACK_FAIL, ACK_OK, ANSWER, Frame, FrameError, Framing, UsbDecoder, hex};
use crate::transport::Transport;

/// Why one exchange with the drive failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// Occurs when the drive sends nothing within the reply timeout: a drive
    /// that stopped answering, a dropped byte, or a broken cable.
    #[error("the drive did not answer: no {stage} within {waited_ms:.1} ms")]
    NoReply {
        /// What the host was waiting for.
        stage: String,
        /// How long it waited, ms.
        waited_ms: f64,
    },
    /// Occurs when the drive answers the RS232 handshake with 'F'.
    #[error("the drive answered 'F' (not ready / bad CRC) to the {stage}")]
    Refused {
        /// Which handshake stage.
        stage: &'static str,
    },
    /// Occurs when the drive's answer fails its checksum or framing.
    #[error("the drive's answer is corrupt: {0}")]
    Corrupt(#[from] FrameError),
    /// Occurs when the answer is well-formed but not what the protocol allows.
    #[error("protocol violation: {0}")]
    Protocol(String),
    /// Occurs when the port itself fails.
    #[error("serial I/O failed: {0}")]
    Io(#[from] io::Error),
}

/// Settings of a link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// Framing on the wire (default `rs232`).
    pub framing: Framing,
    /// Longest wait for each reply stage, s (default `0.010`). Keep it longer
    /// than the drive's RS232 frame timeout (0x2005) so a partial frame has
    /// been dropped by the drive before the host tries again.
    pub reply_timeout: f64,
    /// How often to resend an RS232 OpCode the drive answered with 'F'
    /// ("not ready"), as mrrocpp and ual-arm do (default `3`).
    pub opcode_retries: u32,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            framing: Framing::Rs232,
            reply_timeout: 0.010,
            opcode_retries: 3,
        }
    }
}

/// Counts and durations of the exchanges on a link.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkStats {
    /// Exchanges attempted.
    pub transactions: u64,
    /// Exchanges that failed.
    pub failures: u64,
    /// Sum of exchange durations, s.
    pub total_s: f64,
    /// Longest exchange, s.
    pub max_s: f64,
    /// Bytes found waiting before a request (stale answers) and discarded.
    pub stale_bytes: u64,
    /// RS232 OpCodes resent after an 'F'.
    pub opcode_retries: u64,
}

impl LinkStats {
    /// Mean exchange duration, s (0 if none).
    pub fn mean_s(&self) -> f64 {
        if self.transactions == 0 {
            0.0
        } else {
            self.total_s / self.transactions as f64
        }
    }
}

/// The host end of a serial link to an EPOS drive.
pub struct Link {
    transport: Box<dyn Transport>,
    config: LinkConfig,
    clock: Arc<dyn Clock>,
    inbuf: VecDeque<u8>,
    tap: Option<Box<dyn Write + Send>>,
    stats: LinkStats,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("transport", &self.transport.name())
            .field("config", &self.config)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Link {
    /// A link over `transport`; `clock` timestamps the tap.
    pub fn new(transport: Box<dyn Transport>, config: LinkConfig, clock: Arc<dyn Clock>) -> Self {
        Link {
            transport,
            config,
            clock,
            inbuf: VecDeque::new(),
            tap: None,
            stats: LinkStats::default(),
        }
    }

    /// Prints every request (time, meaning, wire bytes in hex) to `out`.
    pub fn set_tap(&mut self, out: Box<dyn Write + Send>) {
        self.tap = Some(out);
    }

    /// The link's settings.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    /// The name of the transport, e.g. a device path.
    pub fn name(&self) -> String {
        self.transport.name()
    }

    /// Counts and durations so far.
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    fn reply_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.config.reply_timeout)
    }

    /// Sends `request` and returns the drive's answer.
    ///
    /// # Errors
    /// If the drive does not answer in time, refuses, or answers garbage.
    pub fn transact(&mut self, request: &Frame) -> Result<Frame, LinkError> {
        let start = Instant::now();
        if let Some(tap) = self.tap.as_mut() {
            let _ = writeln!(
                tap,
                "{:>11.6} s  {:<5} {:<48} | {}",
                self.clock.seconds(),
                self.config.framing.to_string(),
                request.describe(),
                hex(&request.encode(self.config.framing))
            );
        }
        self.discard_stale()?;
        let result = match self.config.framing {
            Framing::Rs232 => self.transact_rs232(request),
            Framing::Usb => self.transact_usb(request),
        };
        let d = start.elapsed().as_secs_f64();
        self.stats.transactions += 1;
        self.stats.total_s += d;
        self.stats.max_s = self.stats.max_s.max(d);
        if result.is_err() {
            self.stats.failures += 1;
            self.inbuf.clear();
            let _ = self.discard_stale();
        }
        result
    }

    fn discard_stale(&mut self) -> Result<(), LinkError> {
        self.stats.stale_bytes += self.inbuf.len() as u64;
        self.inbuf.clear();
        let mut buf = [0u8; 64];
        loop {
            let n = self.transport.recv(&mut buf, Duration::ZERO)?;
            if n == 0 {
                return Ok(());
            }
            self.stats.stale_bytes += n as u64;
        }
    }

    fn read_byte(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError> {
        loop {
            if let Some(b) = self.inbuf.pop_front() {
                return Ok(Some(b));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let mut buf = [0u8; 64];
            let n = self.transport.recv(&mut buf, deadline - now)?;
            self.inbuf.extend(&buf[..n]);
        }
    }

    fn expect_byte(&mut self, stage: impl Into<String>) -> Result<u8, LinkError> {
        let t = self.reply_timeout();
        match self.read_byte(Instant::now() + t)? {
            Some(b) => Ok(b),
            None => Err(LinkError::NoReply {
                stage: stage.into(),
                waited_ms: t.as_secs_f64() * 1e3,
            }),
        }
    }

    fn transact_rs232(&mut self, request: &Frame) -> Result<Frame, LinkError> {
        let bytes = request.encode_rs232();
        let mut attempt = 0;
        loop {
            self.transport.send(&bytes[..1])?;
            match self.expect_byte("'O' after the OpCode")? {
                ACK_OK => break,
                ACK_FAIL if attempt < self.config.opcode_retries => {
                    attempt += 1;
                    self.stats.opcode_retries += 1;
                }
                ACK_FAIL => return Err(LinkError::Refused { stage: "OpCode" }),
                other => {
                    return Err(LinkError::Protocol(format!(
                        "0x{other:02X} instead of 'O' after the OpCode"
                    )));
                }
            }
        }
        self.transport.send(&bytes[1..])?;
        match self.expect_byte("'O' after the CRC")? {
            ACK_OK => {}
            ACK_FAIL => {
                return Err(LinkError::Refused {
                    stage: "request frame",
                });
            }
            other => {
                return Err(LinkError::Protocol(format!(
                    "0x{other:02X} instead of 'O' after the CRC"
                )));
            }
        }
        let op = self.expect_byte("answer OpCode")?;
        if op != ANSWER {
            return Err(LinkError::Protocol(format!(
                "answer OpCode 0x{op:02X}, expected 0x00"
            )));
        }
        self.transport.send(&[ACK_OK])?;
        let lm1 = self.expect_byte("answer length")?;
        let want = 2 * (usize::from(lm1) + 1) + 2;
        let mut rest = vec![lm1];
        let deadline = Instant::now() + self.reply_timeout();
        while rest.len() < 1 + want {
            match self.read_byte(deadline)? {
                Some(b) => rest.push(b),
                None => {
                    return Err(LinkError::NoReply {
                        stage: format!("answer byte {} of {}", rest.len() + 1, want + 2),
                        waited_ms: self.config.reply_timeout * 1e3,
                    });
                }
            }
        }
        match Frame::decode_rs232(op, &rest) {
            Ok(frame) => {
                self.transport.send(&[ACK_OK])?;
                Ok(frame)
            }
            Err(e) => {
                let _ = self.transport.send(&[ACK_FAIL]);
                Err(e.into())
            }
        }
    }

    fn transact_usb(&mut self, request: &Frame) -> Result<Frame, LinkError> {
        self.transport.send(&request.encode_usb())?;
        let mut dec = UsbDecoder::default();
        let deadline = Instant::now() + self.reply_timeout();
        let mut got = 0usize;
        loop {
            match self.read_byte(deadline)? {
                Some(b) => {
                    got += 1;
                    if let Some(r) = dec.push(b) {
                        let frame = r?;
                        if frame.opcode != ANSWER {
                            return Err(LinkError::Protocol(format!(
                                "answer OpCode 0x{:02X}, expected 0x00",
                                frame.opcode
                            )));
                        }
                        return Ok(frame);
                    }
                }
                None => {
                    return Err(LinkError::NoReply {
                        stage: if got == 0 {
                            "answer".to_string()
                        } else {
                            format!("complete answer ({got} bytes received)")
                        },
                        waited_ms: self.config.reply_timeout * 1e3,
                    });
                }
            }
        }
    }
}
