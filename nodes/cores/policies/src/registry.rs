//! The policy registry: the one place that knows, for each [`PolicyName`], which assets it
//! needs and how a game's policy is made from them. The decider node (assets from its file
//! parameters), `shepherd sim` and the reproduction (assets fitted, built or cached) and the
//! docs all go through it, so a new policy is added here and in its own module of this
//! crate, and nowhere else (docs/architecture.md, "Adding a policy").

use game_model::{ActionDelayPredictor, Rules};

use crate::{DqnMeta, DqnPolicy, IdlePolicy, Lut, PaperLutPolicy, Policy, PolicyName, QNet, RolloutParams, RolloutPolicy, TurningRobot};

/// What a policy may need besides the rules, as its loader finds it: each is asked for
/// only by a policy that needs it (a file parameter, a cache, a fit, a build).
pub trait PolicyAssets {
    type Error;
    /// The action-delay predictor (rollout, and the LUT's build).
    fn predictor(&self) -> Result<ActionDelayPredictor, Self::Error>;
    /// The reward lookup table (paper-lut; built from the predictor if it must be built).
    fn lut(&self) -> Result<Lut, Self::Error>;
    /// The Q-network's weights and what it was trained for (dqn).
    fn dqn(&self) -> Result<(QNet, DqnMeta), Self::Error>;
}

/// A policy's settings that are not assets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolicyOptions {
    /// paper-lut: the heading a still-turning robot is looked up at.
    pub turning: TurningRobot,
    pub rollout: RolloutParams,
}

/// Everything a policy needs, loaded once (and shared by the episodes of a batch).
#[derive(Clone)]
pub enum PolicySpec {
    /// The table, and how a turning robot's state is read from it.
    PaperLut(Lut, TurningRobot),
    Rollout { predictor: ActionDelayPredictor, params: RolloutParams },
    Idle,
    /// A trained Q-network and what it was trained for.
    Dqn { net: QNet, meta: DqnMeta },
}

/// What each policy needs, for docs and error messages: (policy, its assets).
pub fn needs(name: PolicyName) -> &'static str {
    match name {
        PolicyName::PaperLut => "a reward lookup table (built from an action-delay predictor)",
        PolicyName::Rollout => "an action-delay predictor",
        PolicyName::Idle => "nothing",
        PolicyName::Dqn => "a trained Q-network",
    }
}

impl PolicySpec {
    /// The policy `name`, its assets taken from `assets` (only those it needs).
    pub fn load<A: PolicyAssets>(name: PolicyName, options: &PolicyOptions, assets: &A) -> Result<PolicySpec, A::Error> {
        Ok(match name {
            PolicyName::PaperLut => PolicySpec::PaperLut(assets.lut()?, options.turning),
            PolicyName::Rollout => PolicySpec::Rollout { predictor: assets.predictor()?, params: options.rollout.clone() },
            PolicyName::Idle => PolicySpec::Idle,
            PolicyName::Dqn => {
                let (net, meta) = assets.dqn()?;
                PolicySpec::Dqn { net, meta }
            }
        })
    }

    pub fn name(&self) -> PolicyName {
        match self {
            PolicySpec::PaperLut(..) => PolicyName::PaperLut,
            PolicySpec::Rollout { .. } => PolicyName::Rollout,
            PolicySpec::Idle => PolicyName::Idle,
            PolicySpec::Dqn { .. } => PolicyName::Dqn,
        }
    }

    /// The action-delay predictor the policy decides with (none for idle).
    pub fn predictor(&self) -> Option<&ActionDelayPredictor> {
        match self {
            PolicySpec::PaperLut(lut, _) => Some(lut.predictor()),
            PolicySpec::Rollout { predictor, .. } => Some(predictor),
            PolicySpec::Idle => None,
            PolicySpec::Dqn { meta, .. } => Some(&meta.predictor),
        }
    }

    /// The policy of [`PolicySpec::instantiate`], deciding on a camera's belief: its
    /// targets weighed by their found probabilities, and searching when that is worth
    /// more (`crate::search`). Idle stays idle.
    pub fn instantiate_searching(&self, rules: &Rules, seed: u64, search: &crate::SearchParams) -> Box<dyn Policy> {
        let inner = self.instantiate(rules, seed);
        match self.predictor() {
            Some(p) => Box::new(crate::Searching::new(inner, rules.clone(), p.clone(), search.clone())),
            None => inner,
        }
    }

    /// A policy of this kind for one game; `seed` seeds the rollout policy's streams.
    pub fn instantiate(&self, rules: &Rules, seed: u64) -> Box<dyn Policy> {
        match self {
            PolicySpec::PaperLut(lut, turning) => Box::new(PaperLutPolicy::with_turning(lut.clone(), *turning, rules)),
            PolicySpec::Rollout { predictor, params } => Box::new(RolloutPolicy::new(rules.clone(), predictor.clone(), params.clone(), seed)),
            PolicySpec::Idle => Box::new(IdlePolicy),
            PolicySpec::Dqn { net, meta } => Box::new(DqnPolicy::new(net.clone(), meta.clone(), rules.clone())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;

    /// Records which assets were asked for; has none.
    #[derive(Default)]
    struct Asked(RefCell<Vec<&'static str>>);

    impl PolicyAssets for Asked {
        type Error = &'static str;
        fn predictor(&self) -> Result<ActionDelayPredictor, &'static str> {
            self.0.borrow_mut().push("predictor");
            Err("no predictor")
        }
        fn lut(&self) -> Result<Lut, &'static str> {
            self.0.borrow_mut().push("lut");
            Err("no lut")
        }
        fn dqn(&self) -> Result<(QNet, DqnMeta), &'static str> {
            self.0.borrow_mut().push("dqn");
            Err("no dqn")
        }
    }

    /// Each policy asks for exactly the assets it needs (a rollout decider never needs a
    /// table, an idle one nothing), and a missing one is the loader's own error.
    #[test]
    fn each_policy_asks_only_for_its_own_assets() {
        for (name, asked, err) in [(PolicyName::PaperLut, vec!["lut"], Some("no lut")), (PolicyName::Rollout, vec!["predictor"], Some("no predictor")), (PolicyName::Dqn, vec!["dqn"], Some("no dqn")), (PolicyName::Idle, vec![], None)] {
            let a = Asked::default();
            let r = PolicySpec::load(name, &PolicyOptions::default(), &a);
            assert_eq!(*a.0.borrow(), asked, "{name}");
            match (r, err) {
                (Ok(spec), None) => assert_eq!(spec.name(), name),
                (Err(e), Some(want)) => assert_eq!(e, want, "{name}"),
                (r, want) => panic!("{name}: {:?} / {want:?}", r.map(|s| s.name())),
            }
        }
        // Every registered policy is described.
        assert!(PolicyName::ALL.iter().all(|p| !needs(*p).is_empty()));
    }
}
