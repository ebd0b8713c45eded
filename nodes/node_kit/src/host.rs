//! The one host that runs a [`Stepper`] as a node over DDS: `node_runtime`'s shell (command
//! line, `--help`, parameters and their services, sim time, signals), a subscription and a
//! publisher per port of the stepper's table, bad input logged naming the topic, and what
//! the stepper wrote published after each input. A node executable is then a declaration:
//! `fn main() { pipeline::host::run::<EstimatorStepper>() }`.

use node_runtime::{run_node, Inbox, NodeParameters, Started};

use crate::stepper::{Delivery, Ports, Stepper};

/// A stepper that is a node of the set: its name, its parameters, and how they build it.
pub trait Node: Stepper {
    type Params: NodeParameters;
    /// The node's default name (its executable's).
    const NAME: &'static str;
    /// Parameter names (or groups) that may be set while it runs.
    const LIVE: &'static [&'static str] = &[];
    fn from_params(p: &Self::Params) -> anyhow::Result<Self>;
    /// A live parameter change (only `LIVE` names change); an error is logged and the old
    /// values stay.
    fn set_params(&mut self, _p: Self::Params) -> anyhow::Result<()> {
        Ok(())
    }
}

/// Runs `N` as a node until it is told to stop.
pub fn run<N: Node>() {
    run_node(N::NAME, N::LIVE, |Started { mut ros, params, param_changes }: Started<N::Params>| async move {
        let mut stepper = N::from_params(&params)?;
        let ports = Ports::<N>::of();
        // Publishers before subscriptions: what the stepper wrote on being built (latched
        // outputs) goes out first.
        let publish = ports.advertise(&mut ros)?;
        let mut inbox: Inbox<Delivery<N>> = Inbox::new(&ros);
        ports.subscribe(&mut inbox, &mut ros)?;
        if !N::LIVE.is_empty() {
            inbox.add_param_changes(param_changes, |p: N::Params| -> Delivery<N> {
                Box::new(move |s: &mut N| {
                    if let Err(e) = s.set_params(p) {
                        log::error!("{e:#}");
                    }
                })
            });
        }
        publish(&mut stepper);
        while let Some(deliver) = inbox.next().await {
            deliver(&mut stepper);
            stepper.bad().drain(..).for_each(|b| crate::log_bad_input(&b));
            publish(&mut stepper);
        }
        Ok::<(), anyhow::Error>(())
    });
}
