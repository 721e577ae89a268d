//! The Maxon EPOS serial protocol: frames, checksums, both framings, and the
//! object dictionary entries the replay uses (EPOS.md §1–2).
//!
//! A [`Frame`] is an OpCode and its 16-bit data words. It goes on the wire in
//! one of two [`Framing`]s:
//!
//! - [`Framing::Rs232`] (Maxon "protocol V1", EPOS2 on RS232):
//!   `OpCode, Len-1, data (LE words), CRC (LE)`, with a one-byte `'O'`/`'F'`
//!   handshake after the OpCode and after the CRC, in both directions; the
//!   checksum header word is `(OpCode << 8) | (Len-1)`.
//! - [`Framing::Usb`] (Maxon "protocol V2", EPOS2 on USB, all EPOS4):
//!   `0x90 0x02, OpCode, Len, data, CRC`, every 0x90 after the sync doubled,
//!   no handshake; the checksum header word is `(Len << 8) | OpCode`.

pub mod crc;
pub mod objects;

use serde::{Deserialize, Serialize};

pub use self::crc::{crc_ok, crc_words};

/// EPOS2 ReadObject OpCode.
pub const READ_OBJECT: u8 = 0x10;
/// EPOS2 WriteObject OpCode.
pub const WRITE_OBJECT: u8 = 0x11;
/// OpCode of every answer from the drive.
pub const ANSWER: u8 = 0x00;
/// RS232 handshake byte: ready / checksum good.
pub const ACK_OK: u8 = b'O';
/// RS232 handshake byte: not ready / checksum bad.
pub const ACK_FAIL: u8 = b'F';
/// USB framing: data link escape, the first sync byte (doubled when it is data).
pub const DLE: u8 = 0x90;
/// USB framing: start of text, the second sync byte.
pub const STX: u8 = 0x02;

/// Which of Maxon's two serial framings a link speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Framing {
    /// EPOS2 RS232 ("protocol V1"): 'O'/'F' handshake, no sync, no stuffing.
    Rs232,
    /// EPOS2 USB / EPOS4 ("protocol V2"): DLE/STX sync, byte stuffing, no handshake.
    Usb,
}

impl std::fmt::Display for Framing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Framing::Rs232 => "rs232",
            Framing::Usb => "usb",
        })
    }
}

/// One protocol frame: an OpCode and its data words.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Frame {
    /// The OpCode (0x10 ReadObject, 0x11 WriteObject, 0x00 answer).
    pub opcode: u8,
    /// The data words, in order (each sent low byte first).
    pub data: Vec<u16>,
}

/// Why bytes did not decode into a frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Occurs when the received checksum does not match the frame.
    #[error("bad CRC: received 0x{received:04X}, computed 0x{computed:04X}")]
    BadCrc {
        /// The CRC in the frame.
        received: u16,
        /// The CRC of the frame's header and data.
        computed: u16,
    },
    /// Occurs when a USB frame has a lone 0x90 followed by something other
    /// than 0x90 or 0x02.
    #[error("unstuffed DLE 0x90 followed by 0x{0:02X}")]
    BadStuffing(u8),
    /// Occurs when a frame is shorter than its header says.
    #[error("frame truncated: {got} of {want} bytes")]
    Truncated {
        /// Bytes available.
        got: usize,
        /// Bytes the header announced.
        want: usize,
    },
}

impl Frame {
    /// A frame from an OpCode and data bytes (little-endian words; an odd
    /// trailing byte is padded with 0).
    pub fn from_bytes(opcode: u8, bytes: &[u8]) -> Self {
        let data = bytes
            .chunks(2)
            .map(|c| u16::from_le_bytes([c[0], *c.get(1).unwrap_or(&0)]))
            .collect();
        Frame { opcode, data }
    }

    /// The data words as bytes, each word low byte first.
    pub fn data_bytes(&self) -> Vec<u8> {
        self.data.iter().flat_map(|w| w.to_le_bytes()).collect()
    }

    /// EPOS2 ReadObject request: `Index, Subindex, Node-ID`.
    pub fn read_object(index: u16, subindex: u8, node: u8) -> Self {
        Frame {
            opcode: READ_OBJECT,
            data: vec![index, u16::from_le_bytes([subindex, node])],
        }
    }

    /// EPOS2 WriteObject request: `Index, Subindex, Node-ID, Data[4]`.
    pub fn write_object(index: u16, subindex: u8, node: u8, value: u32) -> Self {
        Frame {
            opcode: WRITE_OBJECT,
            data: vec![
                index,
                u16::from_le_bytes([subindex, node]),
                value as u16,
                (value >> 16) as u16,
            ],
        }
    }

    /// The answer to a ReadObject: `ErrorCode, Data[4]`.
    pub fn read_answer(error: u32, value: u32) -> Self {
        Frame {
            opcode: ANSWER,
            data: vec![
                error as u16,
                (error >> 16) as u16,
                value as u16,
                (value >> 16) as u16,
            ],
        }
    }

    /// The answer to a WriteObject: `ErrorCode`.
    pub fn write_answer(error: u32) -> Self {
        Frame {
            opcode: ANSWER,
            data: vec![error as u16, (error >> 16) as u16],
        }
    }

    /// The 32-bit little-endian value made of data words `i` and `i + 1`.
    pub fn dword(&self, i: usize) -> Option<u32> {
        Some(u32::from(*self.data.get(i)?) | (u32::from(*self.data.get(i + 1)?) << 16))
    }

    /// `(index, subindex, node)` of a ReadObject/WriteObject request.
    pub fn address(&self) -> Option<(u16, u8, u8)> {
        let [sub, node] = self.data.get(1)?.to_le_bytes();
        Some((*self.data.first()?, sub, node))
    }

    /// The RS232 checksum: over `(OpCode << 8) | (Len-1)` and the data.
    ///
    /// # Panics
    /// If the frame has no data words (RS232 cannot encode Len = 0).
    pub fn crc_rs232(&self) -> u16 {
        let mut words = vec![u16::from_be_bytes([self.opcode, self.len_minus_one()])];
        words.extend(&self.data);
        crc_words(&words)
    }

    /// The USB checksum: over `(Len << 8) | OpCode` and the data.
    pub fn crc_usb(&self) -> u16 {
        let mut words = vec![u16::from_be_bytes([self.data.len() as u8, self.opcode])];
        words.extend(&self.data);
        crc_words(&words)
    }

    fn len_minus_one(&self) -> u8 {
        assert!(
            !self.data.is_empty() && self.data.len() <= 256,
            "an RS232 frame has 1..=256 data words"
        );
        (self.data.len() - 1) as u8
    }

    /// RS232 wire bytes without the handshakes: `OpCode, Len-1, data, CRC`.
    ///
    /// # Panics
    /// If the frame has no data words or more than 256.
    pub fn encode_rs232(&self) -> Vec<u8> {
        self.encode_rs232_with_crc(self.crc_rs232())
    }

    /// RS232 wire bytes carrying `crc` in place of the right checksum (the
    /// emulator's bad-CRC fault).
    pub(crate) fn encode_rs232_with_crc(&self, crc: u16) -> Vec<u8> {
        let mut out = vec![self.opcode, self.len_minus_one()];
        out.extend(self.data_bytes());
        out.extend(crc.to_le_bytes());
        out
    }

    /// USB wire bytes: `0x90 0x02` then the stuffed `OpCode, Len, data, CRC`.
    ///
    /// # Panics
    /// If the frame has more than 255 data words.
    pub fn encode_usb(&self) -> Vec<u8> {
        self.encode_usb_with_crc(self.crc_usb())
    }

    /// USB wire bytes carrying `crc` in place of the right checksum.
    pub(crate) fn encode_usb_with_crc(&self, crc: u16) -> Vec<u8> {
        assert!(self.data.len() <= 255, "a USB frame has at most 255 words");
        let mut body = vec![self.opcode, self.data.len() as u8];
        body.extend(self.data_bytes());
        body.extend(crc.to_le_bytes());
        let mut out = vec![DLE, STX];
        for b in body {
            out.push(b);
            if b == DLE {
                out.push(DLE);
            }
        }
        out
    }

    /// The wire bytes of this frame in `framing` (RS232 without handshakes).
    pub fn encode(&self, framing: Framing) -> Vec<u8> {
        match framing {
            Framing::Rs232 => self.encode_rs232(),
            Framing::Usb => self.encode_usb(),
        }
    }

    /// Decodes the RS232 bytes that follow the OpCode: `Len-1, data, CRC`.
    ///
    /// # Errors
    /// If `rest` is shorter than `Len-1` announces, or the CRC is wrong.
    pub fn decode_rs232(opcode: u8, rest: &[u8]) -> Result<Self, FrameError> {
        let Some(&lm1) = rest.first() else {
            return Err(FrameError::Truncated { got: 0, want: 1 });
        };
        let want = 1 + 2 * (usize::from(lm1) + 1) + 2;
        if rest.len() < want {
            return Err(FrameError::Truncated {
                got: rest.len(),
                want,
            });
        }
        let frame = Frame::from_bytes(opcode, &rest[1..want - 2]);
        let received = u16::from_le_bytes([rest[want - 2], rest[want - 1]]);
        let computed = frame.crc_rs232();
        if received != computed {
            return Err(FrameError::BadCrc { received, computed });
        }
        Ok(frame)
    }

    /// Decodes one complete USB frame from wire bytes (sync, stuffed body).
    ///
    /// # Errors
    /// If the bytes hold no complete frame, or it fails its CRC or stuffing.
    pub fn decode_usb(bytes: &[u8]) -> Result<Self, FrameError> {
        let mut dec = UsbDecoder::default();
        for &b in bytes {
            if let Some(r) = dec.push(b) {
                return r;
            }
        }
        Err(FrameError::Truncated {
            got: bytes.len(),
            want: bytes.len() + 1,
        })
    }

    /// One line naming the request or answer, e.g. `WriteObject 0x2030-00 node 1 = 0x000001F4`.
    pub fn describe(&self) -> String {
        match (self.opcode, self.address()) {
            (READ_OBJECT, Some((i, s, n))) => format!("ReadObject 0x{i:04X}-{s:02X} node {n}"),
            (WRITE_OBJECT, Some((i, s, n))) => format!(
                "WriteObject 0x{i:04X}-{s:02X} node {n} = 0x{:08X}",
                self.dword(2).unwrap_or(0)
            ),
            (ANSWER, _) => match self.data.len() {
                2 => format!("Answer error 0x{:08X}", self.dword(0).unwrap_or(0)),
                4 => format!(
                    "Answer error 0x{:08X} data 0x{:08X}",
                    self.dword(0).unwrap_or(0),
                    self.dword(2).unwrap_or(0)
                ),
                _ => format!("Answer {:04X?}", self.data),
            },
            _ => format!("OpCode 0x{:02X} {:04X?}", self.opcode, self.data),
        }
    }
}

/// Bytes as space-separated upper-case hex, e.g. `90 02 10`.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&format!("{b:02X}"));
    }
    s
}

/// Incremental decoder of USB-framed bytes: push bytes, get frames.
///
/// It hunts for `0x90 0x02`, removes stuffing, and restarts on a fresh sync
/// inside a frame (a lone 0x90 then 0x02).
#[derive(Debug, Default, Clone)]
pub struct UsbDecoder {
    in_frame: bool,
    pending_dle: bool,
    body: Vec<u8>,
}

impl UsbDecoder {
    /// Forgets any partial frame and hunts for the next sync.
    pub fn reset(&mut self) {
        *self = UsbDecoder::default();
    }

    /// Whether a frame has started and is not complete yet.
    pub fn in_frame(&self) -> bool {
        self.in_frame
    }

    /// Feeds one byte; returns a frame (or why it was bad) when one completes.
    pub fn push(&mut self, b: u8) -> Option<Result<Frame, FrameError>> {
        if !self.in_frame {
            if self.pending_dle && b == STX {
                self.in_frame = true;
                self.pending_dle = false;
                self.body.clear();
            } else {
                self.pending_dle = b == DLE;
            }
            return None;
        }
        if self.pending_dle {
            self.pending_dle = false;
            match b {
                DLE => self.body.push(DLE),
                STX => {
                    self.body.clear();
                    return None;
                }
                other => {
                    self.reset();
                    return Some(Err(FrameError::BadStuffing(other)));
                }
            }
        } else if b == DLE {
            self.pending_dle = true;
            return None;
        } else {
            self.body.push(b);
        }
        if self.body.len() >= 2 {
            let want = 2 + 2 * usize::from(self.body[1]) + 2;
            if self.body.len() == want {
                let body = std::mem::take(&mut self.body);
                self.reset();
                let frame = Frame::from_bytes(body[0], &body[2..want - 2]);
                let received = u16::from_le_bytes([body[want - 2], body[want - 1]]);
                let computed = frame.crc_usb();
                return Some(if received == computed {
                    Ok(frame)
                } else {
                    Err(FrameError::BadCrc { received, computed })
                });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect()
    }

    #[test]
    fn usb_decoder_resyncs_on_a_new_sync() {
        let good = Frame::read_object(0x6041, 0, 1).encode_usb();
        let mut wire = vec![0x90, 0x02, 0x10, 0x02, 0x41];
        wire.extend(&good);
        assert_eq!(
            Frame::decode_usb(&wire),
            Ok(Frame::read_object(0x6041, 0, 1))
        );
    }

    #[test]
    fn usb_decoder_reports_bad_stuffing_and_crc() {
        assert_eq!(
            Frame::decode_usb(&bytes("90 02 10 02 90 61")),
            Err(FrameError::BadStuffing(0x61))
        );
        let mut wire = Frame::read_object(0x6041, 0, 1).encode_usb();
        let n = wire.len();
        wire[n - 1] ^= 0x01;
        assert!(matches!(
            Frame::decode_usb(&wire),
            Err(FrameError::BadCrc { .. })
        ));
    }

    #[test]
    fn rs232_decoder_checks_length_and_crc() {
        let wire = Frame::read_answer(0, 0x0137).encode_rs232();
        assert_eq!(
            Frame::decode_rs232(wire[0], &wire[1..]),
            Ok(Frame::read_answer(0, 0x0137))
        );
        assert!(matches!(
            Frame::decode_rs232(wire[0], &wire[1..wire.len() - 1]),
            Err(FrameError::Truncated { .. })
        ));
        let mut bad = wire.clone();
        bad[4] ^= 0x40;
        assert!(matches!(
            Frame::decode_rs232(bad[0], &bad[1..]),
            Err(FrameError::BadCrc { .. })
        ));
    }

    #[test]
    fn describe_names_the_object() {
        assert_eq!(
            Frame::write_object(0x2030, 0, 1, 500).describe(),
            "WriteObject 0x2030-00 node 1 = 0x000001F4"
        );
        assert_eq!(
            Frame::read_object(0x6064, 0, 1).describe(),
            "ReadObject 0x6064-00 node 1"
        );
    }
}
