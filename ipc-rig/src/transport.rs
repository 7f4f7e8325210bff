//! Byte transports for the rig protocol: a UDP socket and a serial line (raw termios through
//! `libc`), with a pseudo-terminal pair for tests and the emulator.
//!
//! Both carry the same wire format (COBS frames with a `0x00` delimiter, see
//! [`crate::protocol`]): a UDP datagram holds one frame, a serial line a stream of them.
//! Receiving waits with a deadline (`ppoll`, nanosecond resolution on Linux).

use crate::protocol::{Deframer, FrameError};
use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::time::{Duration, Instant};

/// Where the rig is, parsed from the controller's `io_backend` URL.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// `udp://HOST:PORT[?bind=IP:PORT]`
    Udp { rig: SocketAddr, bind: Option<SocketAddr>, text: String },
    /// `serial:///dev/ttyXXX[?baud=N]`
    Serial { path: String, baud: u32 },
}

/// Why a back-end could not be opened, with what to do about it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}: {}", self.kind(), self.message())]
pub enum OpenError {
    BadUrl(String),
    UnknownScheme(String),
    Busy(String),
    NoDevice(String),
    Permission(String),
    NoAnswer(String),
    /// The rig answers, but one side has a key (io_key_file) the other does not share.
    KeyMismatch(String),
    Io(String),
}

impl OpenError {
    /// The message (what failed and how to fix it).
    pub fn message(&self) -> &str {
        match self {
            OpenError::BadUrl(m)
            | OpenError::UnknownScheme(m)
            | OpenError::Busy(m)
            | OpenError::NoDevice(m)
            | OpenError::Permission(m)
            | OpenError::NoAnswer(m)
            | OpenError::KeyMismatch(m)
            | OpenError::Io(m) => m,
        }
    }
    /// Short name of the failure class.
    pub fn kind(&self) -> &'static str {
        match self {
            OpenError::BadUrl(_) => "bad URL",
            OpenError::UnknownScheme(_) => "unknown scheme",
            OpenError::Busy(_) => "port busy",
            OpenError::NoDevice(_) => "no device",
            OpenError::Permission(_) => "permission denied",
            OpenError::NoAnswer(_) => "no answer from the rig",
            OpenError::KeyMismatch(_) => "keys differ",
            OpenError::Io(_) => "I/O error",
        }
    }
}

/// Baud rates a serial back-end accepts.
pub fn supported_bauds() -> Vec<u32> {
    let mut v = vec![9600, 19200, 38400, 57600, 115200, 230400];
    #[cfg(target_os = "linux")]
    v.extend([460800, 500000, 576000, 921600, 1000000, 1500000, 2000000, 3000000, 4000000]);
    v
}

fn baud_constant(baud: u32) -> Option<libc::speed_t> {
    Some(match baud {
        9600 => libc::B9600,
        19200 => libc::B19200,
        38400 => libc::B38400,
        57600 => libc::B57600,
        115200 => libc::B115200,
        230400 => libc::B230400,
        #[cfg(target_os = "linux")]
        460800 => libc::B460800,
        #[cfg(target_os = "linux")]
        500000 => libc::B500000,
        #[cfg(target_os = "linux")]
        576000 => libc::B576000,
        #[cfg(target_os = "linux")]
        921600 => libc::B921600,
        #[cfg(target_os = "linux")]
        1000000 => libc::B1000000,
        #[cfg(target_os = "linux")]
        1500000 => libc::B1500000,
        #[cfg(target_os = "linux")]
        2000000 => libc::B2000000,
        #[cfg(target_os = "linux")]
        3000000 => libc::B3000000,
        #[cfg(target_os = "linux")]
        4000000 => libc::B4000000,
        _ => return None,
    })
}

const USAGE: &str = "use \"fmi\", \"udp://HOST:PORT\" (e.g. udp://192.168.1.50:5005) or \
                     \"serial:///dev/ttyXXX?baud=N\" (e.g. serial:///dev/ttyACM0?baud=1000000)";

fn parse_query(query: &str, url: &str, allowed: &[&str]) -> Result<Vec<(String, String)>, OpenError> {
    let mut out = Vec::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair
            .split_once('=')
            .ok_or_else(|| OpenError::BadUrl(format!("\"{url}\": query item \"{pair}\" is not KEY=VALUE ({USAGE})")))?;
        if !allowed.contains(&k) {
            return Err(OpenError::BadUrl(format!(
                "\"{url}\": unknown option \"{k}\" (allowed: {})",
                if allowed.is_empty() { "none".to_string() } else { allowed.join(", ") }
            )));
        }
        out.push((k.to_string(), v.to_string()));
    }
    Ok(out)
}

impl Endpoint {
    /// Parse an `io_backend` URL other than `"fmi"`.
    pub fn parse(url: &str) -> Result<Endpoint, OpenError> {
        let Some((scheme, rest)) = url.split_once("://") else {
            return Err(OpenError::BadUrl(format!("\"{url}\" is not a URL ({USAGE})")));
        };
        match scheme {
            "udp" => {
                let (hostport, query) = rest.split_once('?').unwrap_or((rest, ""));
                let hostport = hostport.trim_end_matches('/');
                let Some((host, port)) = hostport.rsplit_once(':') else {
                    return Err(OpenError::BadUrl(format!(
                        "\"{url}\": no port; write udp://HOST:PORT, e.g. udp://127.0.0.1:5005"
                    )));
                };
                if host.is_empty() {
                    return Err(OpenError::BadUrl(format!("\"{url}\": no host; write udp://HOST:PORT")));
                }
                let port: u16 = port.parse().ok().filter(|p| *p != 0).ok_or_else(|| {
                    OpenError::BadUrl(format!("\"{url}\": port \"{port}\" is not a number in 1..65535"))
                })?;
                let host = host.trim_start_matches('[').trim_end_matches(']');
                let rig = (host, port)
                    .to_socket_addrs()
                    .map_err(|e| OpenError::BadUrl(format!("\"{url}\": cannot resolve host \"{host}\": {e}")))?
                    .next()
                    .ok_or_else(|| OpenError::BadUrl(format!("\"{url}\": host \"{host}\" has no address")))?;
                let mut bind = None;
                for (k, v) in parse_query(query, url, &["bind"])? {
                    if k == "bind" {
                        bind = Some(v.parse::<SocketAddr>().map_err(|_| {
                            OpenError::BadUrl(format!(
                                "\"{url}\": bind=\"{v}\" is not IP:PORT (the local address to receive on)"
                            ))
                        })?);
                    }
                }
                Ok(Endpoint::Udp { rig, bind, text: url.to_string() })
            }
            "serial" => {
                let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
                if !path.starts_with('/') {
                    return Err(OpenError::BadUrl(format!(
                        "\"{url}\": the device must be an absolute path: serial:///dev/ttyUSB0?baud=1000000 \
                         (three slashes)"
                    )));
                }
                let mut baud = 115200;
                for (k, v) in parse_query(query, url, &["baud"])? {
                    if k == "baud" {
                        baud = v.parse::<u32>().ok().filter(|b| baud_constant(*b).is_some()).ok_or_else(|| {
                            OpenError::BadUrl(format!(
                                "\"{url}\": baud={v} is not a supported rate (supported: {})",
                                supported_bauds().iter().map(|b| b.to_string()).collect::<Vec<_>>().join(", ")
                            ))
                        })?;
                    }
                }
                Ok(Endpoint::Serial { path: path.to_string(), baud })
            }
            other => Err(OpenError::UnknownScheme(format!("\"{url}\": unknown scheme \"{other}\" ({USAGE})"))),
        }
    }
}

// ------------------------------------------------------------------------------------------
// Waiting on a file descriptor with a deadline
// ------------------------------------------------------------------------------------------

/// Wait until `fd` is readable (or writable with `write`) or `deadline` passes (None: forever).
/// Returns whether it is ready.
pub fn wait_fd(fd: RawFd, write: bool, deadline: Option<Instant>) -> io::Result<bool> {
    wait_events(fd, write, deadline).map(|r| r != 0)
}

/// As [`wait_fd`], returning the poll events (0 on time-out).
fn wait_events(fd: RawFd, write: bool, deadline: Option<Instant>) -> io::Result<libc::c_short> {
    loop {
        let mut pfd = libc::pollfd { fd, events: if write { libc::POLLOUT } else { libc::POLLIN }, revents: 0 };
        let remaining = deadline.map(|d| d.saturating_duration_since(Instant::now()));
        let r = poll_one(&mut pfd, remaining);
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::Interrupted {
                continue;
            }
            return Err(e);
        }
        if r == 0 {
            return Ok(0);
        }
        return Ok(pfd.revents);
    }
}

#[cfg(target_os = "linux")]
fn poll_one(pfd: &mut libc::pollfd, timeout: Option<Duration>) -> libc::c_int {
    let ts = timeout.map(|t| libc::timespec { tv_sec: t.as_secs() as libc::time_t, tv_nsec: t.subsec_nanos() as _ });
    let tsp = ts.as_ref().map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: one valid pollfd, a valid or null timespec, no signal mask change.
    unsafe { libc::ppoll(pfd, 1, tsp, std::ptr::null()) }
}

#[cfg(not(target_os = "linux"))]
fn poll_one(pfd: &mut libc::pollfd, timeout: Option<Duration>) -> libc::c_int {
    // poll(2) has millisecond resolution: round up so that a deadline is never cut short.
    let ms = timeout.map_or(-1, |t| ((t.as_nanos() + 999_999) / 1_000_000).min(i32::MAX as u128) as libc::c_int);
    unsafe { libc::poll(pfd, 1, ms) }
}

/// Sleep until `deadline` (nanosecond-resolution timer; see [`set_precise_timers`]).
pub fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        std::thread::sleep(deadline - now);
    }
}

/// Ask the kernel for the least timer slack on the calling thread (Linux: the default 50 us
/// slack delays every wake-up by up to that much). Harmless elsewhere.
pub fn set_precise_timers() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_TIMERSLACK takes an integer and affects only the calling thread.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

// ------------------------------------------------------------------------------------------
// Serial lines
// ------------------------------------------------------------------------------------------

fn errno_open_error(path: &str, e: io::Error, what: &str) -> OpenError {
    match e.raw_os_error() {
        Some(libc::ENOENT) | Some(libc::ENODEV) | Some(libc::ENXIO) => OpenError::NoDevice(format!(
            "no device {path}: is the rig bridge plugged in and powered? List candidates with \
             `ls /dev/ttyUSB* /dev/ttyACM*` (or `ls /dev/serial/by-id/`) and set io_backend to the right one"
        )),
        Some(libc::EACCES) | Some(libc::EPERM) => OpenError::Permission(format!(
            "{what} {path}: permission denied: add your user to the group owning it (usually `dialout`: \
             `sudo usermod -aG dialout $USER`, then log in again)"
        )),
        Some(libc::EBUSY) | Some(libc::EWOULDBLOCK) => OpenError::Busy(format!(
            "{path} is busy: another program holds it (another controller instance, a serial monitor, \
             ModemManager...); close it (`fuser -v {path}` shows who)"
        )),
        _ => OpenError::Io(format!("{what} {path}: {e}")),
    }
}

/// Put an open terminal into raw 8N1 mode at `baud`, no flow control, non-blocking reads.
fn make_raw(fd: RawFd, baud: u32) -> io::Result<()> {
    let speed = baud_constant(baud).ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "unsupported baud"))?;
    // SAFETY: termios is plain data; fd is an open terminal.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return Err(io::Error::last_os_error());
        }
        libc::cfmakeraw(&mut t);
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        t.c_cflag &= !(libc::CSTOPB | libc::PARENB | libc::CRTSCTS);
        t.c_iflag &= !(libc::IXON | libc::IXOFF | libc::IXANY);
        t.c_cc[libc::VMIN] = 0;
        t.c_cc[libc::VTIME] = 0;
        if libc::cfsetispeed(&mut t, speed) != 0 || libc::cfsetospeed(&mut t, speed) != 0 {
            return Err(io::Error::last_os_error());
        }
        if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
            return Err(io::Error::last_os_error());
        }
        libc::tcflush(fd, libc::TCIOFLUSH);
    }
    Ok(())
}

/// Open a serial device for exclusive use: raw mode, `flock` and `TIOCEXCL` so that a second
/// opener is refused as busy.
pub fn open_serial(path: &str, baud: u32) -> Result<OwnedFd, OpenError> {
    let cpath = std::ffi::CString::new(path).map_err(|_| OpenError::BadUrl(format!("{path}: NUL in path")))?;
    // SAFETY: a valid C string; the returned fd is owned below.
    let fd = unsafe { libc::open(cpath.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC) };
    if fd < 0 {
        return Err(errno_open_error(path, io::Error::last_os_error(), "cannot open"));
    }
    // SAFETY: fd was just opened and is owned by nobody else.
    let owned = unsafe { OwnedFd::from_raw_fd(fd) };
    if unsafe { libc::isatty(fd) } != 1 {
        return Err(OpenError::NoDevice(format!(
            "{path} is not a serial device (not a terminal): point io_backend at the rig bridge's tty"
        )));
    }
    if unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        return Err(errno_open_error(path, io::Error::last_os_error(), "cannot lock"));
    }
    // Refuses later opens by other (non-root) processes too; flock above covers root.
    unsafe { libc::ioctl(fd, libc::TIOCEXCL as _) };
    make_raw(fd, baud).map_err(|e| OpenError::Io(format!("cannot configure {path} at {baud} baud: {e}")))?;
    Ok(owned)
}

/// A pseudo-terminal pair: the rig (emulator) side and the path of the side a controller opens.
pub struct PtyPair {
    /// The emulator's end.
    pub master: OwnedFd,
    /// Kept open so that the line stays up while no controller has it open.
    pub slave: OwnedFd,
    /// Path of the slave device (`/dev/pts/N`), for `serial://PATH`.
    pub path: String,
}

/// Create a pseudo-terminal pair in raw mode.
pub fn open_pty() -> io::Result<PtyPair> {
    let mut master: libc::c_int = -1;
    let mut slave: libc::c_int = -1;
    // SAFETY: out-pointers to two ints; name/termios/winsize null.
    let r = unsafe {
        libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut())
    };
    if r != 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: both fds were just created and are owned here.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let mut name = [0 as libc::c_char; 256];
    // SAFETY: buffer of the given length.
    if unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) } != 0 {
        return Err(io::Error::last_os_error());
    }
    let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }.to_string_lossy().into_owned();
    make_raw(slave.as_raw_fd(), 115200)?;
    for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
        unsafe {
            let fl = libc::fcntl(fd, libc::F_GETFL);
            libc::fcntl(fd, libc::F_SETFL, fl | libc::O_NONBLOCK);
            libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC);
        }
    }
    Ok(PtyPair { master, slave, path })
}

// ------------------------------------------------------------------------------------------
// Transport
// ------------------------------------------------------------------------------------------

fn hung_up() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "the serial line hung up (device unplugged or the rig side closed)")
}

/// One block received: the raw (COBS-decoded) frame bytes, or why the block is not a frame.
pub type Block = Result<Vec<u8>, FrameError>;

enum Kind {
    /// Controller side: connected to the rig's address.
    UdpClient(UdpSocket),
    /// Rig side: bound, answers whoever sent the last datagram (unless the peer is locked: then
    /// only [`Transport::accept_sender`] moves it, after the frame was authenticated).
    UdpServer { sock: UdpSocket, peer: Option<SocketAddr>, lock_peer: bool },
    /// A serial device or the master side of a pty.
    Stream(OwnedFd),
}

/// A bidirectional frame transport.
pub struct Transport {
    kind: Kind,
    deframer: Deframer,
    pending: VecDeque<Block>,
    /// UDP: the sender of each pending block; of the block last returned by `recv`.
    senders: VecDeque<Option<SocketAddr>>,
    last_sender: Option<SocketAddr>,
    description: String,
}

impl Transport {
    /// Controller side of a UDP link: a socket connected to `rig` (so that only the rig's
    /// datagrams are accepted and an unreachable port is reported as "connection refused").
    pub fn udp_client(rig: SocketAddr, bind: Option<SocketAddr>, text: &str) -> Result<Transport, OpenError> {
        let local = bind.unwrap_or_else(|| {
            if rig.is_ipv4() {
                SocketAddr::from(([0, 0, 0, 0], 0))
            } else {
                SocketAddr::from(([0u16; 8], 0))
            }
        });
        let sock = UdpSocket::bind(local).map_err(|e| match e.kind() {
            io::ErrorKind::AddrInUse => OpenError::Busy(format!(
                "\"{text}\": local port {local} is busy (another controller instance or program receives on it): \
                 stop it or choose another bind=IP:PORT"
            )),
            io::ErrorKind::AddrNotAvailable => {
                OpenError::BadUrl(format!("\"{text}\": bind address {local} is not an address of this machine"))
            }
            _ => OpenError::Io(format!("\"{text}\": cannot open a UDP socket on {local}: {e}")),
        })?;
        sock.connect(rig).map_err(|e| OpenError::Io(format!("\"{text}\": cannot address the rig at {rig}: {e}")))?;
        sock.set_nonblocking(true).map_err(|e| OpenError::Io(format!("\"{text}\": {e}")))?;
        Ok(Transport::new(Kind::UdpClient(sock), format!("udp rig {rig}")))
    }

    /// Rig side of a UDP link.
    pub fn udp_server(listen: SocketAddr) -> io::Result<Transport> {
        let sock = UdpSocket::bind(listen)?;
        sock.set_nonblocking(true)?;
        let addr = sock.local_addr()?;
        Ok(Transport::new(Kind::UdpServer { sock, peer: None, lock_peer: false }, format!("udp {addr}")))
    }

    /// Controller side of a serial line.
    pub fn serial(path: &str, baud: u32) -> Result<Transport, OpenError> {
        let fd = open_serial(path, baud)?;
        Ok(Transport::new(Kind::Stream(fd), format!("serial {path} at {baud} baud")))
    }

    /// Either end of a byte stream already open (the emulator's pty master).
    pub fn stream(fd: OwnedFd, description: &str) -> Transport {
        Transport::new(Kind::Stream(fd), description.to_string())
    }

    fn new(kind: Kind, description: String) -> Transport {
        Transport {
            kind,
            deframer: Deframer::new(),
            pending: VecDeque::new(),
            senders: VecDeque::new(),
            last_sender: None,
            description,
        }
    }

    /// UDP rig side: answer only the sender of the last frame accepted with
    /// [`Transport::accept_sender`], not whoever sent the last datagram (a keyed rig: a forger's
    /// datagram must not redirect the answers).
    pub fn lock_peer(&mut self) {
        if let Kind::UdpServer { lock_peer, .. } = &mut self.kind {
            *lock_peer = true;
        }
    }

    /// UDP rig side: the sender of the block last received becomes the peer answers go to.
    pub fn accept_sender(&mut self) {
        if let (Kind::UdpServer { peer, .. }, Some(from)) = (&mut self.kind, self.last_sender) {
            *peer = Some(from);
        }
    }

    /// Send to the sender of the block last received (UDP; the stream otherwise), whoever the
    /// peer is: a keyed rig's refusal of a SYNC goes to the host that sent it.
    pub fn reply_to_sender(&mut self, wire: &[u8]) -> io::Result<()> {
        match (&self.kind, self.last_sender) {
            (Kind::UdpServer { sock, .. }, Some(to)) => sock.send_to(wire, to).map(|_| ()),
            (Kind::UdpServer { .. }, None) => Ok(()),
            _ => self.send(wire),
        }
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    /// The local address of a UDP transport.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.kind {
            Kind::UdpClient(s) | Kind::UdpServer { sock: s, .. } => s.local_addr().ok(),
            Kind::Stream(_) => None,
        }
    }

    fn fd(&self) -> RawFd {
        match &self.kind {
            Kind::UdpClient(s) | Kind::UdpServer { sock: s, .. } => s.as_raw_fd(),
            Kind::Stream(fd) => fd.as_raw_fd(),
        }
    }

    /// Send wire bytes (one or more encoded frames). A UDP server with no peer yet drops them.
    pub fn send(&mut self, wire: &[u8]) -> io::Result<()> {
        match &mut self.kind {
            Kind::UdpClient(s) => s.send(wire).map(|_| ()),
            Kind::UdpServer { sock, peer, .. } => match peer {
                Some(p) => sock.send_to(wire, *p).map(|_| ()),
                None => Ok(()),
            },
            Kind::Stream(fd) => {
                let fd = fd.as_raw_fd();
                let mut rest = wire;
                let give_up = Instant::now() + Duration::from_millis(100);
                while !rest.is_empty() {
                    // SAFETY: valid buffer of the given length.
                    let n = unsafe { libc::write(fd, rest.as_ptr() as *const libc::c_void, rest.len()) };
                    if n > 0 {
                        rest = &rest[n as usize..];
                        continue;
                    }
                    let e = io::Error::last_os_error();
                    match e.kind() {
                        io::ErrorKind::Interrupted => continue,
                        io::ErrorKind::WouldBlock => {
                            if !wait_fd(fd, true, Some(give_up))? {
                                return Err(io::Error::new(io::ErrorKind::TimedOut, "serial line does not drain"));
                            }
                        }
                        _ if e.raw_os_error() == Some(libc::EIO) => return Err(hung_up()),
                        _ => return Err(e),
                    }
                }
                Ok(())
            }
        }
    }

    /// Read what is available now into the pending queue; Ok(false) if nothing was there.
    fn read_available(&mut self) -> io::Result<bool> {
        let mut buf = [0u8; 2048];
        let mut got = false;
        loop {
            let mut sender = None;
            let n = match &mut self.kind {
                Kind::UdpClient(s) => match s.recv(&mut buf) {
                    Ok(n) => n,
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(got),
                    Err(e) => return Err(e),
                },
                Kind::UdpServer { sock, peer, lock_peer } => match sock.recv_from(&mut buf) {
                    Ok((n, from)) => {
                        if !*lock_peer {
                            *peer = Some(from);
                        }
                        sender = Some(from);
                        n
                    }
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(got),
                    // An ICMP error from an earlier send to a peer that went away.
                    Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                    Err(e) => return Err(e),
                },
                Kind::Stream(fd) => {
                    // SAFETY: valid buffer.
                    let n = unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr() as *mut libc::c_void, buf.len()) };
                    if n > 0 {
                        n as usize
                    } else if n == 0 {
                        // VMIN = VTIME = 0: no data now (a hang-up shows in poll, see recv)
                        return Ok(got);
                    } else {
                        let e = io::Error::last_os_error();
                        match e.kind() {
                            io::ErrorKind::WouldBlock => return Ok(got),
                            io::ErrorKind::Interrupted => continue,
                            // the other side of a pty is closed
                            _ if e.raw_os_error() == Some(libc::EIO) => {
                                if got {
                                    return Ok(true);
                                }
                                return Err(hung_up());
                            }
                            _ => return Err(e),
                        }
                    }
                }
            };
            got = true;
            let (pending, senders) = (&mut self.pending, &mut self.senders);
            self.deframer.push(&buf[..n], |b| {
                pending.push_back(b);
                senders.push_back(sender);
            });
            if !matches!(self.kind, Kind::Stream(_)) {
                // A datagram is a whole frame: its end delimits it even without the 0x00.
                if buf[n - 1] != 0 {
                    self.deframer.push(&[0], |b| {
                        pending.push_back(b);
                        senders.push_back(sender);
                    });
                }
            }
        }
    }

    /// The next block, waiting until `deadline` (None: forever). `Ok(None)`: nothing came.
    pub fn recv(&mut self, deadline: Option<Instant>) -> io::Result<Option<Block>> {
        loop {
            if let Some(b) = self.pending.pop_front() {
                self.last_sender = self.senders.pop_front().flatten();
                return Ok(Some(b));
            }
            if self.read_available()? {
                continue;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return Ok(None);
            }
            let events = wait_events(self.fd(), false, deadline)?;
            if events == 0 {
                // Timed out; one last non-blocking read.
                self.read_available()?;
                let b = self.pending.pop_front();
                self.last_sender = self.senders.pop_front().flatten();
                return Ok(b);
            }
            if events & (libc::POLLHUP | libc::POLLERR) != 0 && matches!(self.kind, Kind::Stream(_)) {
                // Readable because the line is gone: drain what is left, then report it.
                if !self.read_available()? {
                    return Err(hung_up());
                }
            }
        }
    }

    /// Throw away everything received so far (stale frames of an earlier session).
    pub fn discard_input(&mut self) {
        while let Ok(true) = self.read_available() {}
        self.pending.clear();
        self.senders.clear();
        self.deframer.clear();
    }
}
