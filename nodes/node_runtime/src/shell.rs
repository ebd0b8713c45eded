//! The shell every node executable runs in, so that an executable is wiring only: the
//! command line and parameters (served over the parameter services), sim time, logging,
//! SIGINT/SIGTERM, and one inbox that merges the node's subscriptions into a stream of its
//! own input type, logging (and skipping) samples that do not decode.

use std::future::Future;
use std::pin::Pin;

use futures::stream::{SelectAll, Stream, StreamExt};
use shepherd_msgs::RosMessage;
use tokio::sync::watch;

use crate::args::RosArgs;
use crate::params::{flatten, NodeParameters};
use crate::ros::RosNode;
use crate::topic::TopicDef;
use crate::RuntimeError;

/// A started node: the ROS node, its resolved parameters, and the accepted changes to the
/// parameters it applies while running.
pub struct Started<P> {
    pub ros: RosNode,
    pub params: P,
    pub param_changes: watch::Receiver<P>,
}

/// Runs a node executable: parses `--ros-args`, resolves the parameters `P`, creates the
/// node, serves its parameters (`live` names may be set while it runs), follows `/clock`
/// when it has `use_sim_time` set, then runs `body` on a single-threaded runtime. An error
/// (from start-up or from `body`) is logged and the process exits 1.
pub fn run_node<P, F, Fut, E>(default_name: &'static str, live: &'static [&'static str], body: F)
where
    P: NodeParameters,
    F: FnOnce(Started<P>) -> Fut,
    Fut: Future<Output = Result<(), E>>,
    E: From<RuntimeError> + AsRef<dyn std::error::Error + Send + Sync + 'static>,
{
    // `--help`, or anything outside `--ros-args` (a node takes no options of its own): the
    // parameters and how to set them, before anything joins the network.
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let outside = RosArgs::parse(argv, default_name).map(|a| a.other).unwrap_or_default();
    if let Some(first) = outside.first() {
        let help = usage::<P>(default_name, live);
        if first == "--help" || first == "-h" {
            print!("{help}");
            std::process::exit(0);
        }
        eprint!("[ERROR] [{default_name}]: unknown option '{first}' (a node takes its settings as parameters, after --ros-args)\n\n{help}");
        std::process::exit(2);
    }
    let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("[ERROR] [{default_name}]: cannot start the async runtime: {e}");
            std::process::exit(1);
        }
    };
    let result = rt.block_on(async {
        let (mut ros, params) = RosNode::init::<P>(default_name)?;
        let param_changes = ros.serve_parameters(&params, live)?;
        if let Some(task) = ros.clock_task()? {
            tokio::spawn(task);
        }
        body(Started { ros, params, param_changes }).await
    });
    if let Err(e) = result {
        let e: &(dyn std::error::Error + 'static) = e.as_ref();
        eprintln!("[ERROR] [{default_name}]: {}", crate::error_chain(e));
        std::process::exit(1);
    }
    // Let the last samples (and the node's leave announcement) go out.
    std::thread::sleep(std::time::Duration::from_millis(100));
}

/// A node executable's `--help`: how to run it, and each parameter (dotted names for the
/// fields of a group) with its default and its description; `live` ones can be set while
/// it runs.
pub fn usage<P: NodeParameters>(node: &str, live: &[&str]) -> String {
    let mut s = format!(
        "Usage: {node} [--ros-args [-p NAME:=VALUE]... [--params-file FILE]... [-r FROM:=TO]... [--log-level [NAME:=]LEVEL]]\n\n\
         A ROS 2 node; it takes its settings as parameters (ros2 param, launch files). Parameters,\n\
         with their defaults ('live': may be set while it runs, e.g. ros2 param set):\n"
    );
    let defaults = flatten(&P::default());
    for (name, doc) in P::descriptions() {
        let mine: Vec<_> = defaults.iter().filter(|(k, _)| k == name || k.starts_with(&format!("{name}."))).collect();
        let tag = if live.contains(&name) { " (live)" } else { "" };
        match mine.as_slice() {
            [(k, v)] if k == name => s.push_str(&format!("\n  {name} = {v}{tag}\n      {doc}\n")),
            _ => {
                s.push_str(&format!("\n  {name}.*{tag}\n      {doc}\n"));
                for (k, v) in mine {
                    s.push_str(&format!("      {k} = {v}\n"));
                }
            }
        }
    }
    s
}

/// What waiting on an inbox gave.
pub enum Next<E> {
    Input(E),
    /// The deadline passed first.
    Timeout,
    /// SIGINT or SIGTERM: the node should stop.
    Shutdown,
}

/// A node's inputs, merged: every subscription (wrapped into the node's input type `E`) and
/// any other stream (parameter changes), until shutdown.
pub struct Inbox<E> {
    streams: SelectAll<Pin<Box<dyn Stream<Item = E>>>>,
    shutdown: Pin<Box<dyn Future<Output = ()>>>,
    stopped: bool,
}

impl<E: 'static> Inbox<E> {
    pub fn new(ros: &RosNode) -> Self {
        Inbox { streams: SelectAll::new(), shutdown: Box::pin(ros.shutdown_signal()), stopped: false }
    }

    /// Subscribes to `def` (remapped as the command line says); each sample arrives as
    /// `wrap(sample)`. A sample that does not decode is logged, naming the topic, and skipped.
    pub fn subscribe<M: RosMessage + 'static>(&mut self, ros: &mut RosNode, def: &TopicDef<M>, wrap: impl Fn(M) -> E + 'static) -> Result<(), RuntimeError> {
        let sub = ros.subscription(def)?;
        let topic = def.name;
        let samples = futures::stream::unfold(sub, move |sub| async move {
            loop {
                match sub.async_take().await {
                    Ok((m, _)) => return Some((m, sub)),
                    Err(e) => log::error!("ignored a bad sample on {topic}: {e:?}"),
                }
            }
        });
        self.streams.push(Box::pin(samples.map(wrap)));
        Ok(())
    }

    /// Adds another source of inputs.
    pub fn add(&mut self, s: impl Stream<Item = E> + 'static) {
        self.streams.push(Box::pin(s));
    }

    /// Adds the accepted parameter changes of a node, each as `wrap(new parameters)`.
    pub fn add_param_changes<P: Clone + Send + Sync + 'static>(&mut self, rx: watch::Receiver<P>, wrap: impl Fn(P) -> E + 'static) {
        let changes = futures::stream::unfold(rx, |mut rx| async move {
            rx.changed().await.ok()?;
            let p = rx.borrow_and_update().clone();
            Some((p, rx))
        });
        self.add(changes.map(wrap));
    }

    /// The next input; `None` once the node is told to stop (or every source has ended).
    pub async fn next(&mut self) -> Option<E> {
        match self.next_until(None).await {
            Next::Input(e) => Some(e),
            Next::Timeout | Next::Shutdown => None,
        }
    }

    /// The next input, unless `deadline` passes first.
    pub async fn next_until(&mut self, deadline: Option<tokio::time::Instant>) -> Next<E> {
        if self.stopped {
            return Next::Shutdown;
        }
        let timeout = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = &mut self.shutdown => {
                self.stopped = true;
                Next::Shutdown
            }
            e = self.streams.next() => match e {
                Some(e) => Next::Input(e),
                None => {
                    self.stopped = true;
                    Next::Shutdown
                }
            },
            _ = timeout => Next::Timeout,
        }
    }
}
