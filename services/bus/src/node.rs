use std::path::PathBuf;

use aeos_types::Message;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::error::reason;
use crate::{stop, BusConfig, BusError, Publisher, Subscriber, Transport, Waiter};

pub(crate) type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
pub(crate) type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

const MAX_SUBSCRIBERS: usize = 8;
const MAX_NODES: usize = 32;
const MAX_BORROWED: usize = 2;
const MAX_NOTIFIERS: usize = 32;
const MAX_LISTENERS: usize = 16;

/// One process's membership in a bus domain: an iceoryx2 node.
pub struct Bus {
    node: Node<ipc::Service>,
    config: BusConfig,
    iceoryx2: Config,
}

impl Bus {
    /// Joins the domain as node `name`, first removing what dead processes of the domain left.
    pub fn open(config: BusConfig, name: &str) -> Result<Bus, BusError> {
        if !config.transport.is_built() {
            return Err(BusError::TransportNotBuilt {
                transport: config.transport.as_str(),
            });
        }
        stop::install();
        let iceoryx2 = iceoryx2_config(&config)?;
        refuse_foreign_files(&config)?;
        let removed = remove_dead_nodes(&iceoryx2);
        if removed > 0 {
            tracing::info!(
                "domain {}: removed the resources of {removed} dead process(es)",
                config.domain
            );
        }
        let node_name = NodeName::new(name).map_err(|e| BusError::Node {
            name: name.to_string(),
            reason: reason(e),
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&iceoryx2)
            .create::<ipc::Service>()
            .map_err(|e| BusError::Node {
                name: name.to_string(),
                reason: reason(e),
            })?;
        close_management_segment(&config);
        Ok(Bus {
            node,
            config,
            iceoryx2,
        })
    }

    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    pub fn publisher<T: Message>(&self) -> Result<Publisher<T>, BusError> {
        #[cfg(feature = "copy-transport")]
        if self.copies::<T>() {
            return Publisher::create_copy(&self.config);
        }
        Publisher::create(
            self.open_pubsub::<T>()?,
            self.open_event(T::TOPIC)?,
            &self.config,
        )
    }

    pub fn subscriber<T: Message>(&self) -> Result<Subscriber<T>, BusError> {
        #[cfg(feature = "copy-transport")]
        if self.copies::<T>() {
            return Subscriber::create_copy(&self.config.domain);
        }
        Subscriber::create(self.open_pubsub::<T>()?, Some(self.open_event(T::TOPIC)?))
    }

    /// A subscriber that is read and never waited on (a stage's side input): it takes no
    /// wake-ups, so a [`Waiter`] cannot attach it.
    pub fn side_subscriber<T: Message>(&self) -> Result<Subscriber<T>, BusError> {
        #[cfg(feature = "copy-transport")]
        if self.copies::<T>() {
            return Subscriber::create_copy(&self.config.domain);
        }
        Subscriber::create(self.open_pubsub::<T>()?, None)
    }

    pub fn waiter(&self) -> Result<Waiter, BusError> {
        match self.config.transport {
            Transport::ZeroCopy => Waiter::create(),
            #[cfg(feature = "copy-transport")]
            Transport::Copy => Ok(Waiter::create_copy()),
            // `Bus::open` refused it.
            #[cfg(not(feature = "copy-transport"))]
            Transport::Copy => Err(BusError::TransportNotBuilt {
                transport: Transport::Copy.as_str(),
            }),
        }
    }

    /// Whether `T` goes through the copy transport: every topic but the services' status,
    /// which is the node's own reporting and stays on iceoryx2.
    #[cfg(feature = "copy-transport")]
    fn copies<T: Message>(&self) -> bool {
        self.config.transport == Transport::Copy && T::TOPIC != aeos_types::ServiceStatus::TOPIC
    }

    /// True once SIGINT or SIGTERM has arrived, whatever arrived after it.
    pub fn termination_requested(&self) -> bool {
        stop::requested()
    }

    /// Removes the resources of dead processes of this domain; returns how many were removed.
    pub fn remove_dead_nodes(&self) -> usize {
        remove_dead_nodes(&self.iceoryx2)
    }

    fn open_pubsub<T: Message>(&self) -> Result<PubSubFactory<T>, BusError> {
        self.node
            .service_builder(&service_name(T::TOPIC)?)
            .publish_subscribe::<T>()
            .enable_safe_overflow(false)
            .subscriber_max_buffer_size(T::SUBSCRIBER_BUFFER)
            .subscriber_max_borrowed_samples(MAX_BORROWED)
            .history_size(0)
            .max_publishers(T::MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| BusError::Service {
                topic: T::TOPIC.to_string(),
                reason: reason(e),
            })
    }

    fn open_event(&self, topic: &str) -> Result<EventFactory, BusError> {
        self.node
            .service_builder(&service_name(topic)?)
            .event()
            .max_notifiers(MAX_NOTIFIERS)
            .max_listeners(MAX_LISTENERS)
            .max_nodes(MAX_NODES + 4)
            .open_or_create()
            .map_err(|e| BusError::Service {
                topic: topic.to_string(),
                reason: reason(e),
            })
    }

    /// Shared-memory files of a domain still present in `/dev/shm` (none after a clean stop).
    pub fn shared_memory_files(config: &BusConfig) -> Vec<PathBuf> {
        let Ok(prefix) = config.prefix() else {
            return Vec::new();
        };
        let Ok(entries) = std::fs::read_dir("/dev/shm") else {
            return Vec::new();
        };
        entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .map(|e| e.path())
            .collect()
    }

    /// Counts the nodes of a domain (alive, dead or inaccessible) without joining it.
    pub fn node_count(config: &BusConfig) -> Result<usize, BusError> {
        let iceoryx2 = iceoryx2_config(config)?;
        let mut count = 0;
        Node::<ipc::Service>::list(&iceoryx2, |_| {
            count += 1;
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::Node {
            name: config.domain.clone(),
            reason: reason(e),
        })?;
        Ok(count)
    }

    /// Ends a domain once no process uses it: removes dead nodes' resources and then the
    /// domain's node-management segment, which iceoryx2 keeps for the next process. Returns
    /// the shared-memory files still left (empty after a clean stop).
    pub fn close_domain(config: &BusConfig) -> Result<Vec<PathBuf>, BusError> {
        Self::clean_domain(config)?;
        if Self::node_count(config)? == 0 {
            for file in Self::shared_memory_files(config) {
                let is_management = file
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().ends_with(".global_mgmt"));
                if is_management {
                    if let Err(e) = std::fs::remove_file(&file) {
                        tracing::warn!("cannot remove {}: {e}", file.display());
                    }
                }
            }
            // The copy transport's socket directory, once its publishers are gone.
            #[cfg(feature = "copy-transport")]
            if let Ok(dir) = crate::uds::socket_dir(&config.domain) {
                let _ = std::fs::remove_dir(dir);
            }
        }
        Ok(Self::shared_memory_files(config))
    }

    /// Removes the resources of dead processes of a domain without joining it.
    pub fn clean_domain(config: &BusConfig) -> Result<usize, BusError> {
        Ok(remove_dead_nodes(&iceoryx2_config(config)?))
    }
}

fn service_name(topic: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(topic).map_err(|e| BusError::Service {
        topic: topic.to_string(),
        reason: reason(e),
    })
}

fn iceoryx2_config(config: &BusConfig) -> Result<Config, BusError> {
    let domain_ok = !config.domain.is_empty()
        && config.domain.len() <= 32
        && config
            .domain
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !domain_ok {
        return Err(BusError::InvalidDomain {
            domain: config.domain.clone(),
            reason: "use 1 to 32 of A-Z a-z 0-9 _ -".to_string(),
        });
    }
    let mut iceoryx2 = match &config.iceoryx2_config {
        Some(path) => {
            let shown = path.display().to_string();
            let file_path = FilePath::new(shown.as_bytes()).map_err(|e| BusError::Config {
                path: shown.clone(),
                reason: reason(e),
            })?;
            Config::from_file(&file_path).map_err(|e| BusError::Config {
                path: shown.clone(),
                reason: reason(e),
            })?
        }
        None => Config::default(),
    };
    iceoryx2.global.prefix =
        FileName::new(config.prefix()?.as_bytes()).map_err(|e| BusError::InvalidDomain {
            domain: config.domain.clone(),
            reason: reason(e),
        })?;
    let root = crate::user_space::user_space()?.iceoryx2_root();
    let root_text = format!("{}/", root.display());
    let root_path =
        iceoryx2::prelude::Path::new(root_text.as_bytes()).map_err(|e| BusError::UserSpace {
            reason: format!(
                "{root_text} is not usable as iceoryx2's root path: {}",
                reason(e)
            ),
        })?;
    iceoryx2.global.set_root_path(&root_path);
    Ok(iceoryx2)
}

/// A file of this domain's names that another user made is refused before iceoryx2 opens
/// it (they could only have made it after seeing the name earlier this boot).
fn refuse_foreign_files(config: &BusConfig) -> Result<(), BusError> {
    use std::os::unix::fs::MetadataExt;
    let own = crate::private_dir::own_uid();
    for path in Bus::shared_memory_files(config) {
        if let Ok(meta) = std::fs::symlink_metadata(&path) {
            if meta.uid() != own {
                return Err(BusError::ForeignFile {
                    path,
                    owner: meta.uid(),
                });
            }
        }
    }
    Ok(())
}

/// iceoryx2 leaves the domain's node-management segment writable by every user (mode 666),
/// and 8 bytes written into it make every later start fail; this user alone needs it.
fn close_management_segment(config: &BusConfig) {
    use std::os::unix::fs::PermissionsExt;
    for path in Bus::shared_memory_files(config) {
        let is_management = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(".global_mgmt"));
        if !is_management {
            continue;
        }
        let open = std::fs::metadata(&path).map(|m| m.permissions().mode() & 0o077 != 0);
        if open.unwrap_or(false) {
            if let Err(e) = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
            {
                tracing::warn!("cannot make {} private: {e}", path.display());
            }
        }
    }
}

fn remove_dead_nodes(iceoryx2: &Config) -> usize {
    let mut removed = 0;
    let listed = Node::<ipc::Service>::list(iceoryx2, |state| {
        if let NodeState::Dead(dead) = state {
            let name = dead
                .details()
                .as_ref()
                .map(|d| d.name().to_string())
                .unwrap_or_default();
            match dead.try_remove_stale_resources() {
                Ok(()) => {
                    tracing::info!("removed the stale resources of dead node {name:?}");
                    removed += 1;
                }
                Err(e) => tracing::warn!("cannot remove dead node {name:?}: {e:?}"),
            }
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        tracing::warn!("cannot list the nodes of the domain: {e:?}");
    }
    removed
}
