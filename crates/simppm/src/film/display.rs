//! A live view of the render in the [tev](https://github.com/Tom94/tev)
//! image viewer, over tev's TCP protocol (as pbrt-v4's `--display-server`).
//!
//! The protocol, as tev reads it: each packet is a little-endian `u32`
//! holding the packet's whole length (these four bytes included), a type
//! byte, then its fields: booleans as one byte, integers and floats
//! little-endian, strings NUL-terminated. Two packets are used:
//! - *create image* (type 4): grab focus, name, width, height (`i32`), the
//!   channel count (`i32`) and the channel names;
//! - *update image* v3 (type 6): grab focus, name, the channel count and
//!   names, the rectangle `x y width height` (`i32`), then per channel an
//!   offset and a stride (`i64`, in floats) into the `f32` pixel data that
//!   follows. Pixels go interleaved RGB (offsets 0, 1, 2, strides 3), in
//!   strips of rows that keep each packet under [`MAX_PACKET_FLOATS`] floats.
//!
//! A viewer that is not listening, or goes away, is an error of
//! [`TevDisplay::show`]; the next call tries again (and creates the image
//! anew), so a render can keep going and reconnect when tev comes back.
//!
//! [`LiveDisplay`] runs a [`TevDisplay`] on a thread of its own, fed through
//! a queue of one frame (a newer frame replaces one not yet sent): a viewer
//! that is slow, stalled or gone never holds up a pass or the final write.

use crate::error::{Error, Result};
use std::io::Write;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::{mpsc, Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

/// Packet type: create an image.
const CREATE_IMAGE: u8 = 4;
/// Packet type: update a rectangle of an image, with offsets and strides.
const UPDATE_IMAGE_V3: u8 = 6;
/// The most pixel floats one update packet carries (16 MiB of data).
pub const MAX_PACKET_FLOATS: usize = 4 << 20;
/// How long a connection attempt may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// How long one write may block (tev busy or stalled).
const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// The channels sent.
const CHANNELS: [&str; 3] = ["R", "G", "B"];

/// A tev window showing one image.
#[derive(Debug)]
pub struct TevDisplay {
    address: String,
    name: String,
    width: u32,
    height: u32,
    stream: Option<TcpStream>,
}

/// Checks a `HOST:PORT` address's form (the host is resolved on connecting).
pub fn check_address(address: &str) -> Result<()> {
    let bad = |why: &str| Error::Display {
        address: address.to_owned(),
        message: format!("{why} (expected HOST:PORT, e.g. 127.0.0.1:14158, tev's default)"),
    };
    let (host, port) = address.rsplit_once(':').ok_or_else(|| bad("no port"))?;
    if host.is_empty() {
        return Err(bad("no host"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(bad(&format!("'{port}' is not a port number"))),
    }
}

/// Appends a packet's fields.
#[derive(Default)]
struct Packet(Vec<u8>);

impl Packet {
    fn new(kind: u8) -> Self {
        let mut p = Self(Vec::new());
        p.0.extend_from_slice(&[0; 4]);
        p.0.push(kind);
        p
    }
    fn bool(mut self, v: bool) -> Self {
        self.0.push(u8::from(v));
        self
    }
    fn i32(mut self, v: i32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i64(mut self, v: i64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn str(mut self, s: &str) -> Self {
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
        self
    }
    fn channels(self) -> Self {
        CHANNELS
            .iter()
            .fold(self.i32(CHANNELS.len() as i32), |p, c| p.str(c))
    }
    /// The bytes, with the length in front.
    fn finish(mut self) -> Vec<u8> {
        let len = u32::try_from(self.0.len()).unwrap_or(u32::MAX);
        self.0[..4].copy_from_slice(&len.to_le_bytes());
        self.0
    }
}

impl TevDisplay {
    /// A display of a `width` × `height` image called `name` in the tev at
    /// `address` (`HOST:PORT`). Nothing is sent until [`TevDisplay::show`].
    pub fn new(address: &str, name: &str, width: u32, height: u32) -> Result<Self> {
        check_address(address)?;
        // tev reads the names as C strings.
        let name = name.replace('\0', "");
        Ok(Self {
            address: address.to_owned(),
            name,
            width,
            height,
            stream: None,
        })
    }

    /// The address as given.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// Whether the last [`TevDisplay::show`] left a connection open.
    pub fn connected(&self) -> bool {
        self.stream.is_some()
    }

    fn error(&self, message: String) -> Error {
        Error::Display {
            address: self.address.clone(),
            message,
        }
    }

    fn connect(&self) -> Result<TcpStream> {
        let addrs: Vec<SocketAddr> = self
            .address
            .to_socket_addrs()
            .map_err(|e| self.error(format!("cannot resolve the host: {e}")))?
            .collect();
        let mut last = None;
        for addr in addrs {
            match TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT) {
                Ok(s) => {
                    s.set_write_timeout(Some(WRITE_TIMEOUT))
                        .and_then(|()| s.set_nodelay(true))
                        .map_err(|e| self.error(e.to_string()))?;
                    return Ok(s);
                }
                Err(e) => last = Some(e),
            }
        }
        Err(self.error(match last {
            Some(e) => format!(
                "cannot connect ({e}): is tev running and listening there (`tev --hostname {}`)?",
                self.address
            ),
            None => "the host has no address".into(),
        }))
    }

    /// The packets that show `image` (row 0 at the top, `width × height`
    /// pixels): create, then updates in strips of rows.
    fn packets(&self, image: &[[f32; 3]]) -> Vec<Vec<u8>> {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut packets = vec![Packet::new(CREATE_IMAGE)
            .bool(true)
            .str(&self.name)
            .i32(self.width as i32)
            .i32(self.height as i32)
            .channels()
            .finish()];
        let rows = (MAX_PACKET_FLOATS / (3 * w.max(1))).max(1);
        for y0 in (0..h).step_by(rows) {
            let n = rows.min(h - y0);
            let mut p = Packet::new(UPDATE_IMAGE_V3)
                .bool(false)
                .str(&self.name)
                .channels()
                .i32(0)
                .i32(y0 as i32)
                .i32(self.width as i32)
                .i32(n as i32);
            for c in 0..3 {
                p = p.i64(c);
            }
            for _ in 0..3 {
                p = p.i64(3);
            }
            for px in &image[y0 * w..(y0 + n) * w] {
                for v in px {
                    p.0.extend_from_slice(&v.to_le_bytes());
                }
            }
            packets.push(p.finish());
        }
        packets
    }

    /// Shows `image` (row 0 at the top, `width × height` pixels), connecting
    /// first if no connection is open.
    pub fn show(&mut self, image: &[[f32; 3]]) -> Result<()> {
        if image.len() != self.width as usize * self.height as usize {
            return Err(self.error(format!(
                "an image of {} pixels does not fit {}x{}",
                image.len(),
                self.width,
                self.height
            )));
        }
        // A fresh connection creates the image (tev may have been restarted).
        let (mut stream, fresh) = match self.stream.take() {
            Some(s) => (s, false),
            None => (self.connect()?, true),
        };
        let packets = self.packets(image);
        let skip = usize::from(!fresh);
        for p in &packets[skip..] {
            if let Err(e) = stream.write_all(p) {
                return Err(self.error(format!("lost the connection ({e})")));
            }
        }
        self.stream = Some(stream);
        Ok(())
    }
}

/// The frame queue between the render and the display thread.
#[derive(Debug, Default)]
struct Slot {
    /// The newest frame not yet taken by the display thread.
    frame: Option<Vec<[f32; 3]>>,
    /// No more frames will come: send the one queued, then end.
    closed: bool,
}

#[derive(Debug, Default)]
struct Queue {
    slot: Mutex<Slot>,
    ready: Condvar,
}

impl Queue {
    /// The slot, also after a panic of the other side (its contents stay
    /// consistent: each change is one assignment).
    fn lock(&self) -> MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A [`TevDisplay`] on a thread of its own. [`LiveDisplay::offer`] never
/// blocks on the viewer: a frame the thread has not yet taken is replaced by
/// the newer one (frames are dropped, passes never wait).
#[derive(Debug)]
pub struct LiveDisplay {
    queue: Arc<Queue>,
    /// Disconnected when the display thread ends.
    ended: mpsc::Receiver<()>,
}

impl LiveDisplay {
    /// Starts the thread showing the frames offered on `display`. Each
    /// failure to show a frame (tev not listening, a lost connection) goes
    /// to `on_error`, on the display thread; the next frame tries again.
    pub fn spawn(mut display: TevDisplay, mut on_error: impl FnMut(Error) + Send + 'static) -> Result<Self> {
        let queue = Arc::new(Queue::default());
        let (done, ended) = mpsc::channel::<()>();
        let theirs = queue.clone();
        let address = display.address().to_owned();
        std::thread::Builder::new()
            .name("tev".into())
            .spawn(move || {
                // Dropped as the thread ends, however it ends.
                let _done = done;
                loop {
                    let frame = {
                        let mut slot = theirs.lock();
                        loop {
                            if let Some(f) = slot.frame.take() {
                                break f;
                            }
                            if slot.closed {
                                return;
                            }
                            slot = theirs.ready.wait(slot).unwrap_or_else(|e| e.into_inner());
                        }
                    };
                    if let Err(e) = display.show(&frame) {
                        on_error(e);
                    }
                }
            })
            .map_err(|e| Error::Display {
                address,
                message: format!("cannot start the display thread: {e}"),
            })?;
        Ok(Self { queue, ended })
    }

    /// Queues `image` to be shown, replacing a frame not yet taken; returns
    /// at once.
    pub fn offer(&self, image: Vec<[f32; 3]>) {
        self.queue.lock().frame = Some(image);
        self.queue.ready.notify_one();
    }

    /// Lets the thread send the frame queued, waiting at most `wait` for
    /// it: whether everything offered was sent (or given up) in time. The
    /// thread is left behind when not; it ends with the process.
    pub fn finish(self, wait: Duration) -> bool {
        self.queue.lock().closed = true;
        self.queue.ready.notify_one();
        !matches!(
            self.ended.recv_timeout(wait),
            Err(mpsc::RecvTimeoutError::Timeout)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_must_be_host_and_port() {
        assert!(check_address("127.0.0.1:14158").is_ok());
        assert!(check_address("localhost:1").is_ok());
        assert!(check_address("[::1]:14158").is_ok());
        for bad in ["14158", ":14158", "host:", "host:0", "host:99999", "host:x"] {
            let e = check_address(bad).expect_err(bad).to_string();
            assert!(e.contains(bad) && e.contains("HOST:PORT"), "{e}");
        }
    }

    #[test]
    fn packets_hold_their_length_and_split_large_images_into_strips() {
        let w = 1500;
        let h = 2000; // 9M floats: three strips
        let d = TevDisplay::new("127.0.0.1:1", "x", w, h).expect("display");
        let image = vec![[1.0, 2.0, 3.0]; (w * h) as usize];
        let packets = d.packets(&image);
        assert_eq!(packets.len(), 1 + 3);
        for p in &packets {
            assert_eq!(u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize, p.len());
        }
        assert_eq!(packets[0][4], CREATE_IMAGE);
        assert!(packets[1..].iter().all(|p| p[4] == UPDATE_IMAGE_V3));
    }

    #[test]
    fn the_hint_quotes_the_whole_command() {
        let closed = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let address = closed.local_addr().expect("address").to_string();
        drop(closed);
        let mut d = TevDisplay::new(&address, "x", 1, 1).expect("display");
        let e = d.show(&[[0.0; 3]]).expect_err("nobody listens").to_string();
        assert!(e.contains(&format!("(`tev --hostname {address}`)?")), "{e}");
    }

    /// A viewer that accepts and never reads: offering frames never blocks,
    /// and finishing waits no longer than asked.
    #[test]
    fn a_stalled_viewer_holds_up_neither_offers_nor_the_finish() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let address = listener.local_addr().expect("address").to_string();
        let hold = std::thread::spawn(move || {
            let (s, _) = listener.accept().expect("accept");
            std::thread::sleep(Duration::from_secs(30));
            drop(s);
        });
        // 24 MiB a frame: far more than the sockets' buffers hold.
        let (w, h) = (2048u32, 1024u32);
        let display = TevDisplay::new(&address, "x", w, h).expect("display");
        let live = LiveDisplay::spawn(display, |_| {}).expect("spawn");
        let start = std::time::Instant::now();
        for k in 0..20 {
            live.offer(vec![[k as f32; 3]; (w * h) as usize]);
        }
        let offers = start.elapsed();
        let start = std::time::Instant::now();
        assert!(
            !live.finish(Duration::from_millis(300)),
            "a stalled viewer took every frame"
        );
        let finish = start.elapsed();
        // Generous: each blocked write alone would take WRITE_TIMEOUT (10 s).
        assert!(offers < Duration::from_secs(5), "offers took {offers:?}");
        assert!(finish < Duration::from_secs(5), "finish took {finish:?}");
        drop(hold);
    }
}
