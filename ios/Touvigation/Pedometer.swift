// CMPedometer -> `steps` messages (docs/bridge.md "steps"): cumulative steps since the session
// started. The engine learns the user's step length from these and the camera's travel.

import CoreMotion

final class PedometerSource {
    /// Delivered on the main queue.
    var onSteps: ((StepsMessage) -> Void)?

    private let pedometer = CMPedometer()
    private var lastCumulative = 0

    static var isAvailable: Bool {
        CMPedometer.isStepCountingAvailable() && CMPedometer.authorizationStatus() != .denied && CMPedometer.authorizationStatus() != .restricted
    }

    func start() {
        guard CMPedometer.isStepCountingAvailable() else { return }
        lastCumulative = 0
        // The count starts at 0 with the session, so the engine has its reference at once.
        onSteps?(StepsMessage(hostTimeS: hostNowS(), cumulative: 0))
        // The first call asks for Motion & Fitness permission (NSMotionUsageDescription).
        pedometer.startUpdates(from: Date()) { [weak self] data, error in
            let now = hostNowS()
            guard let data, error == nil else { return } // denied or unavailable: no steps, no guessing
            let steps = data.numberOfSteps.intValue
            DispatchQueue.main.async {
                guard let self else { return }
                // The engine rejects a decreasing count; CMPedometer should never give one.
                let cumulative = max(self.lastCumulative, steps)
                self.lastCumulative = cumulative
                self.onSteps?(StepsMessage(hostTimeS: now, cumulative: cumulative))
            }
        }
    }

    func stop() {
        pedometer.stopUpdates()
    }
}
