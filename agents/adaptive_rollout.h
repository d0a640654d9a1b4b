#pragma once
/// \file
/// The umbrella header: everything an agent, a horizon rule or an uncertainty source written
/// outside this repository needs (docs/writing-an-agent.md). Link ar::agents (it brings
/// ar::framework, ar::models and ar::envs).

#include "agents/agent_util.h"
#include "agents/ddpg.h"
#include "agents/dynaq.h"
#include "agents/model_learner.h"
#include "agents/registry.h"
#include "agents/vlearning.h"
#include "envs/env.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/agent.h"
#include "framework/experiment.h"
#include "framework/horizon_rules.h"
#include "framework/labels.h"
#include "framework/loop.h"
#include "framework/particles.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "models/mlp.h"
#include "models/models.h"
#include "models/state.h"
#include "models/training.h"
