#pragma once
// The job process's side (`nbflipd run-job`, hidden from --help; started only by a worker,
// server/JobProcess.h describes the channels): reads the job from stdin, runs it through
// runSimulation and reports progress, frames and the outcome on fd 3.
//
// Test hook: NBFLIP_TEST_CRASH_AT_FRAME=N makes the process die of SIGSEGV when it starts
// computing frame N (NBFLIP_TEST_CRASH_SCENE=NAME limits that to scenes named NAME), so the
// tests can prove that a crashing solver fails its job alone. Nothing else reads these.
namespace nbflip::server {

/// The whole job process; returns its exit status (JobProcess.h lists them).
int runJobProcess();

}  // namespace nbflip::server
