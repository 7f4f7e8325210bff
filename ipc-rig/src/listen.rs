//! The rig's end of a link (the emulator's, or a bridge's): a UDP socket that answers whoever
//! sends, or a new pseudo-terminal pair, and the `io_backend` URL a controller opens to reach it
//! (read back by [`crate::Endpoint::parse`]).

use crate::transport::{open_pty, Transport};
use std::io;
use std::net::SocketAddr;
use std::os::fd::OwnedFd;

/// Why a rig-side UDP address is not one (the text as given is the caller's to name).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ListenAddressError {
    /// Another scheme, or none: the rig side listens on UDP only (a serial line is a pty pair).
    #[error("only udp://IP:PORT is supported")]
    NotUdp,
    /// After `udp://`, not a numeric IP:PORT (a rig side binds; it resolves no host name).
    #[error("\"{0}\" is not IP:PORT")]
    NotIpPort(String),
}

/// The address of `udp://IP:PORT` (PORT 0: any free port).
pub fn parse_listen_address(url: &str) -> Result<SocketAddr, ListenAddressError> {
    let addr = url.strip_prefix("udp://").ok_or(ListenAddressError::NotUdp)?;
    addr.parse().map_err(|_| ListenAddressError::NotIpPort(addr.to_string()))
}

/// Why the rig's end could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ListenError {
    #[error("cannot listen on {addr}: {source}")]
    Udp { addr: SocketAddr, source: io::Error },
    #[error("cannot create a pseudo-terminal pair: {0}")]
    Pty(io::Error),
}

/// The rig's end of an open link.
pub struct RigEnd {
    pub transport: Transport,
    /// What the controller's `io_backend` takes: `udp://IP:PORT` with the port bound, or
    /// `serial:///dev/pts/N?baud=N`.
    pub url: String,
    /// The controller's side of a pty, held open so that the line stays up while no controller
    /// has it open; `None` for UDP.
    pub keep_open: Option<OwnedFd>,
}

impl RigEnd {
    /// Answer on `addr` over UDP.
    pub fn udp(addr: SocketAddr) -> Result<RigEnd, ListenError> {
        let transport = Transport::udp_server(addr).map_err(|source| ListenError::Udp { addr, source })?;
        let local = transport.local_addr().expect("a UDP transport has an address");
        Ok(RigEnd { transport, url: format!("udp://{local}"), keep_open: None })
    }

    /// A new pseudo-terminal pair; `baud` only goes into the URL (a pty has no line speed).
    pub fn pty(baud: u32) -> Result<RigEnd, ListenError> {
        let pty = open_pty().map_err(ListenError::Pty)?;
        let url = format!("serial://{}?baud={baud}", pty.path);
        let transport = Transport::stream(pty.master, &format!("pty {}", pty.path));
        Ok(RigEnd { transport, url, keep_open: Some(pty.slave) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Endpoint;

    #[test]
    fn listen_addresses_are_udp_ip_port() {
        assert_eq!(parse_listen_address("udp://127.0.0.1:5005"), Ok(SocketAddr::from(([127, 0, 0, 1], 5005))));
        assert_eq!(parse_listen_address("127.0.0.1:5005"), Err(ListenAddressError::NotUdp));
        assert_eq!(parse_listen_address("serial:///dev/ttyS0"), Err(ListenAddressError::NotUdp));
        assert_eq!(parse_listen_address("udp://rig:5005"), Err(ListenAddressError::NotIpPort("rig:5005".into())));
    }

    #[test]
    fn the_printed_url_is_one_a_controller_opens() {
        let udp = RigEnd::udp(SocketAddr::from(([127, 0, 0, 1], 0))).unwrap();
        match Endpoint::parse(&udp.url).unwrap() {
            Endpoint::Udp { rig, .. } => assert_eq!(Some(rig), udp.transport.local_addr()),
            other => panic!("{other:?}"),
        }
        assert!(udp.keep_open.is_none());
        let pty = RigEnd::pty(1_000_000).unwrap();
        match Endpoint::parse(&pty.url).unwrap() {
            Endpoint::Serial { path, baud } => {
                assert!(path.starts_with("/dev/"), "{path}");
                assert_eq!(baud, 1_000_000);
            }
            other => panic!("{other:?}"),
        }
        assert!(pty.keep_open.is_some());
    }
}
