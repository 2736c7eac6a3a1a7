<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
	<ControlSet name="steps">
		<objects>
			<ControlLinear name="flexor">
				<is_model_control>true</is_model_control>
				<extrapolate>true</extrapolate>
				<default_min>0.02</default_min>
				<default_max>1</default_max>
				<filter_on>false</filter_on>
				<use_steps>true</use_steps>
				<x_nodes>
					<ControlLinearNode>
						<t>0</t>
						<value>0.050000000000000003</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.10000000000000001</t>
						<value>0.40000000000000002</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.25</t>
						<value>0.59999999999999998</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.40000000000000002</t>
						<value>0.10000000000000001</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.59999999999999998</t>
						<value>0.29999999999999999</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.80000000000000004</t>
						<value>0.20000000000000001</value>
					</ControlLinearNode>
				</x_nodes>
				<min_nodes />
				<max_nodes />
				<kp>100</kp>
				<kv>20</kv>
			</ControlLinear>
			<ControlLinear name="extensor.excitation">
				<is_model_control>true</is_model_control>
				<extrapolate>false</extrapolate>
				<default_min>0.02</default_min>
				<default_max>1</default_max>
				<filter_on>false</filter_on>
				<use_steps>true</use_steps>
				<x_nodes>
					<ControlLinearNode>
						<t>0.050000000000000003</t>
						<value>0.050000000000000003</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.29999999999999999</t>
						<value>0.29999999999999999</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.5</t>
						<value>0.5</value>
					</ControlLinearNode>
					<ControlLinearNode>
						<t>0.90000000000000002</t>
						<value>0.10000000000000001</value>
					</ControlLinearNode>
				</x_nodes>
				<min_nodes />
				<max_nodes />
				<kp>100</kp>
				<kv>20</kv>
			</ControlLinear>
		</objects>
		<groups />
	</ControlSet>
</OpenSimDocument>
