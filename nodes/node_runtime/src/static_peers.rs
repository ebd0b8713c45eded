//! `ROS_STATIC_PEERS` (ROS 2 Iron and later): hosts to discover by unicast, for networks
//! that carry no multicast. RustDDS 0.15 has no initial-peers setting, so a node does what
//! the DDS would: it sends its own participant announcements (SPDP, which RustDDS
//! multicasts on the domain's discovery port and the host loops back) to each listed host,
//! on that host's discovery ports (the multicast port and the unicast ports of participant
//! indices 0..PARTICIPANT_INDICES, as DDS initial peers do). A peer that hears it answers by
//! unicast, and discovery goes on from there as usual.

use std::net::{Ipv4Addr, SocketAddrV4, ToSocketAddrs, UdpSocket};

use crate::RuntimeError;

/// Participant indices whose unicast discovery ports each peer is sent to.
const PARTICIPANT_INDICES: u16 = 10;
/// The SPDP multicast group (RTPS 2.x).
const SPDP_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 1);

/// RTPS well-known ports for `domain`: (multicast discovery port, unicast discovery port of
/// participant index `i`) = (PB + DG·d + d0, PB + DG·d + d1 + PG·i), PB 7400, DG 250, PG 2,
/// d0 0, d1 10.
fn ports(domain: u16) -> (u16, impl Iterator<Item = u16>) {
    let base = 7400 + 250 * domain;
    (base, (0..PARTICIPANT_INDICES).map(move |i| base + 10 + 2 * i))
}

/// The hosts of `ROS_STATIC_PEERS` (`;`-separated names or addresses), resolved to IPv4.
pub fn parse(text: &str) -> Result<Vec<Ipv4Addr>, RuntimeError> {
    let mut out = Vec::new();
    for host in text.split(';').map(str::trim).filter(|h| !h.is_empty()) {
        let bad = |why: String| RuntimeError::Env { name: "ROS_STATIC_PEERS", value: text.to_string(), why };
        let addrs = (host, 0).to_socket_addrs().map_err(|e| bad(format!("cannot resolve '{host}': {e}")))?;
        let v4: Vec<Ipv4Addr> = addrs.filter_map(|a| match a.ip() {
            std::net::IpAddr::V4(ip) => Some(ip),
            std::net::IpAddr::V6(_) => None,
        }).collect();
        if v4.is_empty() {
            return Err(bad(format!("'{host}' has no IPv4 address (only IPv4 discovery is supported)")));
        }
        out.extend(v4);
    }
    out.dedup();
    Ok(out)
}

/// Whether `datagram` is an RTPS message from the participant with GUID prefix `prefix`.
fn from_participant(datagram: &[u8], prefix: &[u8]) -> bool {
    datagram.len() >= 20 && &datagram[..4] == b"RTPS" && &datagram[8..20] == prefix
}

/// Starts forwarding the participant's announcements to `peers` (a thread for the process's
/// life). `prefix`: the participant's GUID prefix.
pub fn start(domain: u16, prefix: [u8; 12], peers: Vec<Ipv4Addr>) -> Result<(), RuntimeError> {
    let (mport, _) = ports(domain);
    let sock = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, Some(socket2::Protocol::UDP)).map_err(|e| RuntimeError::Args(format!("ROS_STATIC_PEERS: cannot open a socket: {e}")))?;
    let fail = |what: &str, e: std::io::Error| RuntimeError::Args(format!("ROS_STATIC_PEERS: cannot {what}: {e}"));
    sock.set_reuse_address(true).map_err(|e| fail("share the discovery port", e))?;
    sock.set_reuse_port(true).map_err(|e| fail("share the discovery port", e))?;
    sock.bind(&SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, mport).into()).map_err(|e| fail(&format!("bind port {mport}"), e))?;
    sock.join_multicast_v4(&SPDP_GROUP, &Ipv4Addr::UNSPECIFIED).map_err(|e| fail("join the discovery group", e))?;
    let rx: UdpSocket = sock.into();
    let tx = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)).map_err(|e| fail("open a sending socket", e))?;
    let targets: Vec<SocketAddrV4> = peers.iter().flat_map(|ip| {
        let (m, unicast) = ports(domain);
        std::iter::once(m).chain(unicast).map(move |p| SocketAddrV4::new(*ip, p))
    }).collect();
    log::info!("ROS_STATIC_PEERS: announcing this participant by unicast to {}", peers.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(", "));
    std::thread::Builder::new()
        .name("static-peers".into())
        .spawn(move || {
            let mut buf = vec![0u8; 65536];
            loop {
                let n = match rx.recv_from(&mut buf) {
                    Ok((n, _)) => n,
                    Err(e) => {
                        // Not a busy loop if the socket keeps failing.
                        log::debug!("ROS_STATIC_PEERS: receive failed: {e}");
                        std::thread::sleep(std::time::Duration::from_millis(100));
                        continue;
                    }
                };
                if from_participant(&buf[..n], &prefix) {
                    for t in &targets {
                        let _ = tx.send_to(&buf[..n], t);
                    }
                }
            }
        })
        .map_err(|e| fail("start its thread", e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peers_are_parsed_and_bad_ones_named() {
        assert_eq!(parse("127.0.0.1; 10.0.0.2;;").unwrap(), [Ipv4Addr::LOCALHOST, Ipv4Addr::new(10, 0, 0, 2)]);
        assert!(parse("").unwrap().is_empty());
        let e = parse("10.0.0.1;no.such.host.invalid").unwrap_err().to_string();
        assert!(e.contains("ROS_STATIC_PEERS") && e.contains("no.such.host.invalid"), "{e}");
    }

    #[test]
    fn discovery_ports_follow_the_rtps_formula() {
        let (m, u) = ports(0);
        assert_eq!(m, 7400);
        assert_eq!(u.take(3).collect::<Vec<_>>(), [7410, 7412, 7414]);
        let (m, mut u) = ports(7);
        assert_eq!((m, u.next()), (9150, Some(9160)));
    }

    #[test]
    fn only_the_participants_own_rtps_messages_are_forwarded() {
        let prefix = [1u8; 12];
        let mut msg = b"RTPS\x02\x04\x01\x12".to_vec();
        msg.extend_from_slice(&prefix);
        assert!(from_participant(&msg, &prefix));
        assert!(!from_participant(&msg, &[2u8; 12]));
        assert!(!from_participant(b"RTPS", &prefix));
    }
}
