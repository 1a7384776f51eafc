//! Whether this machine can reach the Mid-360: an interface on its subnet, and the host
//! address the sensor is told to send to assigned here.

use std::net::Ipv4Addr;

use aeos_livox::LivoxConfig;

use super::Finding;

/// Every IPv4 address of this machine with its netmask and interface name.
fn interfaces() -> std::io::Result<Vec<(String, Ipv4Addr, Ipv4Addr)>> {
    let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs writes a list head we free below.
    if unsafe { libc::getifaddrs(&mut list) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    let mut out = Vec::new();
    let mut cursor = list;
    while !cursor.is_null() {
        // SAFETY: `cursor` walks the list getifaddrs returned, which stays valid until freed.
        let entry = unsafe { &*cursor };
        cursor = entry.ifa_next;
        if entry.ifa_addr.is_null() || entry.ifa_netmask.is_null() {
            continue;
        }
        // SAFETY: ifa_addr points at a sockaddr whose family we check first.
        if i32::from(unsafe { (*entry.ifa_addr).sa_family }) != libc::AF_INET {
            continue;
        }
        // SAFETY: AF_INET addresses are sockaddr_in.
        let (addr, mask) = unsafe {
            (
                *(entry.ifa_addr as *const libc::sockaddr_in),
                *(entry.ifa_netmask as *const libc::sockaddr_in),
            )
        };
        // SAFETY: ifa_name is a NUL-terminated string.
        let name = unsafe { std::ffi::CStr::from_ptr(entry.ifa_name) }
            .to_string_lossy()
            .into_owned();
        out.push((
            name,
            Ipv4Addr::from(u32::from_be(addr.sin_addr.s_addr)),
            Ipv4Addr::from(u32::from_be(mask.sin_addr.s_addr)),
        ));
    }
    // SAFETY: the list from getifaddrs, freed once.
    unsafe { libc::freeifaddrs(list) };
    Ok(out)
}

fn same_subnet(a: Ipv4Addr, b: Ipv4Addr, mask: Ipv4Addr) -> bool {
    u32::from(a) & u32::from(mask) == u32::from(b) & u32::from(mask)
}

pub fn livox_subnet(config: &LivoxConfig) -> Vec<Finding> {
    const WHAT: &str = "Mid-360 network";
    let list = match interfaces() {
        Ok(list) => list,
        Err(e) => {
            return vec![Finding::warn(
                WHAT,
                format!("getifaddrs: {e}"),
                "check the network",
            )]
        }
    };
    let Some(lidar) = config.lidar_ip else {
        let host = config.host_ip;
        return vec![match list.iter().find(|(_, addr, _)| *addr == host) {
            Some((name, _, _)) => Finding::ok(
                WHAT,
                format!("[livox] lidar_ip unset (listen only); host_ip {host} is on {name}"),
            ),
            None => Finding::warn(
                WHAT,
                format!("[livox] lidar_ip unset, and host_ip {host} is on no interface here"),
                format!(
                    "give the Ethernet port facing the sensor {host}/24 (e.g. `ip addr add {host}/24 dev eth0`), \
                     or set [livox] host_ip to this machine's address on the sensor's subnet"
                ),
            ),
        }];
    };
    let on_subnet = list
        .iter()
        .find(|(_, addr, mask)| same_subnet(*addr, lidar, *mask));
    vec![match on_subnet {
        Some((name, addr, _)) if *addr == config.host_ip || lidar.is_loopback() => Finding::ok(
            WHAT,
            format!("{name} has {addr}, on the subnet of the sensor at {lidar}"),
        ),
        Some((name, addr, _)) => Finding::warn(
            WHAT,
            format!("{name} ({addr}) reaches {lidar}, but [livox] host_ip is {}", config.host_ip),
            format!("set [livox] host_ip = \"{addr}\", or the sensor sends to an address nobody has"),
        ),
        None => Finding::fail(
            WHAT,
            format!("no interface on the subnet of the sensor at {lidar}"),
            format!(
                "give the Ethernet port facing the sensor an address on its subnet, e.g. `ip addr add {}/24 dev eth0`",
                config.host_ip
            ),
        ),
    }]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loopback_sensor_is_reachable_and_a_foreign_one_is_not() {
        let config = LivoxConfig {
            lidar_ip: Some(Ipv4Addr::LOCALHOST),
            host_ip: Ipv4Addr::LOCALHOST,
            ..LivoxConfig::default()
        };
        assert_eq!(livox_subnet(&config)[0].verdict, super::super::Verdict::Ok);
        let config = LivoxConfig {
            lidar_ip: Some(Ipv4Addr::new(203, 0, 113, 7)),
            ..LivoxConfig::default()
        };
        assert_eq!(
            livox_subnet(&config)[0].verdict,
            super::super::Verdict::Fail
        );
    }
}
