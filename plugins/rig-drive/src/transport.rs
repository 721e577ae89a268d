//! Byte transports under the protocol: a serial port (a real RS232/USB
//! adapter or one end of a pty pair) and an in-memory pipe for tests.

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A bidirectional byte stream with read timeouts.
pub trait Transport: Send {
    /// Writes all of `bytes`.
    ///
    /// # Errors
    /// If the port fails or the other end is gone.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;

    /// Reads what has arrived into `buf`, waiting up to `timeout` for the
    /// first byte; `Ok(0)` means nothing arrived in time.
    ///
    /// # Errors
    /// If the port fails or the other end is gone.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;

    /// Discards bytes that have arrived but were not read.
    ///
    /// # Errors
    /// If the port fails.
    fn clear_input(&mut self) -> io::Result<()>;

    /// A name for logs, e.g. the device path.
    fn name(&self) -> String;
}

/// A [`Transport`] over a `serialport` port.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    name: String,
}

impl std::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("name", &self.name)
            .finish()
    }
}

impl SerialTransport {
    /// Opens `path` at `baud`, 8N1, no flow control.
    ///
    /// # Errors
    /// If the port cannot be opened or configured.
    pub fn open(path: &str, baud: u32) -> Result<Self, serialport::Error> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()?;
        Ok(SerialTransport {
            port,
            name: path.to_string(),
        })
    }

    /// Wraps an open port, e.g. one end of `serialport::TTYPort::pair()`.
    pub fn from_port(port: Box<dyn serialport::SerialPort>, name: impl Into<String>) -> Self {
        SerialTransport {
            port,
            name: name.into(),
        }
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.port
            .set_timeout(timeout)
            .map_err(|e| io::Error::other(e.to_string()))?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn clear_input(&mut self) -> io::Result<()> {
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(|e| io::Error::other(e.to_string()))
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// How long [`MemoryPipe::recv`] polls (a spin hint between looks, never a
/// `yield_now`) before it sleeps on the condition variable. The other end,
/// an emulator's thread, mostly answers within microseconds, and waking
/// through the condition variable cost tens of them here: Table IV's 41k
/// exchanges, several hand-offs each, took 0.66–0.71 s against 5.6–6.7 s
/// without the polling
/// (four runs each, alternated), and 3.0–3.2 s against 11.3–13.2 s with
/// both cores busy with other work. Yielding instead of the spin hint took
/// 188 s on the busy machine.
const SPIN: Duration = Duration::from_micros(20);

#[derive(Debug, Default)]
struct Channel {
    buf: Mutex<VecDeque<u8>>,
    ready: Condvar,
    closed: AtomicBool,
}

/// One end of an in-memory byte pipe: what one end sends, the other receives.
#[derive(Debug)]
pub struct MemoryPipe {
    rx: Arc<Channel>,
    tx: Arc<Channel>,
    name: &'static str,
}

impl MemoryPipe {
    /// Two connected ends, `("memory:a", "memory:b")`.
    pub fn pair() -> (MemoryPipe, MemoryPipe) {
        let ab = Arc::new(Channel::default());
        let ba = Arc::new(Channel::default());
        (
            MemoryPipe {
                rx: ba.clone(),
                tx: ab.clone(),
                name: "memory:a",
            },
            MemoryPipe {
                rx: ab,
                tx: ba,
                name: "memory:b",
            },
        )
    }
}

impl Drop for MemoryPipe {
    fn drop(&mut self) {
        self.tx.closed.store(true, Ordering::SeqCst);
        self.tx.ready.notify_all();
    }
}

impl Transport for MemoryPipe {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.rx.closed.load(Ordering::SeqCst) {
            return Err(io::Error::new(
                io::ErrorKind::BrokenPipe,
                "the other end of the memory pipe is closed",
            ));
        }
        let mut q = self.tx.buf.lock().expect("pipe lock");
        q.extend(bytes);
        self.tx.ready.notify_all();
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let start = Instant::now();
        let deadline = start + timeout;
        let spin_until = start + SPIN.min(timeout);
        let mut q = self.rx.buf.lock().expect("pipe lock");
        loop {
            if !q.is_empty() {
                let n = buf.len().min(q.len());
                for (slot, b) in buf.iter_mut().zip(q.drain(..n)) {
                    *slot = b;
                }
                return Ok(n);
            }
            if self.rx.closed.load(Ordering::SeqCst) {
                return Err(io::Error::new(
                    io::ErrorKind::BrokenPipe,
                    "the other end of the memory pipe is closed",
                ));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            if now < spin_until {
                drop(q);
                std::hint::spin_loop();
                q = self.rx.buf.lock().expect("pipe lock");
                continue;
            }
            q = self
                .rx
                .ready
                .wait_timeout(q, deadline - now)
                .expect("pipe lock")
                .0;
        }
    }

    fn clear_input(&mut self) -> io::Result<()> {
        self.rx.buf.lock().expect("pipe lock").clear();
        Ok(())
    }

    fn name(&self) -> String {
        self.name.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_pipe_carries_bytes_both_ways_and_times_out() {
        let (mut a, mut b) = MemoryPipe::pair();
        a.send(&[1, 2, 3]).unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(b.recv(&mut buf, Duration::from_millis(10)).unwrap(), 3);
        assert_eq!(&buf[..3], &[1, 2, 3]);
        assert_eq!(b.recv(&mut buf, Duration::from_millis(5)).unwrap(), 0);
        b.send(&[9]).unwrap();
        assert_eq!(a.recv(&mut buf, Duration::from_millis(10)).unwrap(), 1);
        drop(b);
        assert!(a.recv(&mut buf, Duration::from_millis(5)).is_err());
        assert!(a.send(&[1]).is_err());
    }
}
