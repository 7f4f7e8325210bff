//! The `--scheduler` address, checked before a sweep writes anything: a Dask client would wait
//! its connect timeout (30 s) with the results already open, and leave them behind.

use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// How long one address of the scheduler may take to accept a TCP connection. A scheduler on
/// another continent answers in well under a second; only a silently dropping host waits this.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Why the scheduler cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SchedulerError {
    /// Not an address Dask's TCP transports take (a usage error).
    #[error("--scheduler {0}")]
    Malformed(String),
    #[error("the Dask scheduler at {address} cannot be reached: {why} (is it running, and is the port open?)")]
    Unreachable { address: String, why: String },
}

/// Host and port of `address`: `tcp://HOST:PORT`, `tls://`, `ws://`, `wss://` or a bare
/// `HOST:PORT` (Dask's default protocol is TCP).
pub fn host_port(address: &str) -> Result<(String, u16), SchedulerError> {
    let malformed = |why: &str| SchedulerError::Malformed(format!("{address}: {why}, e.g. tcp://head-node:8786"));
    let rest = match address.split_once("://") {
        Some(("tcp" | "tls" | "ws" | "wss", rest)) => rest,
        Some((scheme, _)) => return Err(malformed(&format!("'{scheme}://' is not a TCP transport of Dask"))),
        None => address,
    };
    let rest = rest.trim_end_matches('/');
    let (host, port) = rest.rsplit_once(':').ok_or_else(|| malformed("no port"))?;
    let port: u16 = port.parse().map_err(|_| malformed(&format!("'{port}' is not a port number")))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() || port == 0 {
        return Err(malformed("needs a host and a port other than 0"));
    }
    Ok((host.to_string(), port))
}

/// Ok if some address of the scheduler's host accepts a TCP connection on its port.
pub fn check_reachable(address: &str) -> Result<(), SchedulerError> {
    let (host, port) = host_port(address)?;
    let unreachable = |why: String| SchedulerError::Unreachable { address: address.to_string(), why };
    let addrs: Vec<_> = (host.as_str(), port)
        .to_socket_addrs()
        .map_err(|e| unreachable(format!("host '{host}' not found ({e})")))?
        .collect();
    let mut last = String::from("the host has no address");
    for a in &addrs {
        match TcpStream::connect_timeout(a, CONNECT_TIMEOUT) {
            Ok(_) => return Ok(()),
            Err(e) => last = format!("{a}: {e}"),
        }
    }
    Err(unreachable(last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_are_read_as_dask_writes_them() {
        assert_eq!(host_port("tcp://head-node:8786").unwrap(), ("head-node".into(), 8786));
        assert_eq!(host_port("10.0.0.2:8786").unwrap(), ("10.0.0.2".into(), 8786));
        assert_eq!(host_port("tls://[::1]:8786/").unwrap(), ("::1".into(), 8786));
        for bad in ["tcp://head-node", "ucx://h:1", "tcp://h:port", "tcp://:8786", "tcp://h:0"] {
            let e = host_port(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn a_listening_port_is_reachable_and_a_closed_one_is_named() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let open = format!("tcp://{}", listener.local_addr().unwrap());
        check_reachable(&open).unwrap();
        drop(listener);
        // The port just freed: nothing listens there (connection refused at once).
        let e = check_reachable(&open).unwrap_err().to_string();
        assert!(e.contains(&open) && e.contains("cannot be reached"), "{e}");
    }
}
